"""How the gear assembly is measured: the task's predicates (held, near the peg, seated), Table 2's trials
(a sub-task alone from a common start state, a method's full pick → move → insert, a composed run) and the
tables, robustness, selection and wasted-activation summaries the reproduction reports.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from skillweave.compose.composer import run_activation
from skillweave.core.episode import STATE, image_key
from skillweave.core.results import wilson_interval
from skillweave.core.validation import InvalidInputError
from skillweave.envs.recording import FrameRecorder
from skillweave.tasks.gear.env import PEG_TOP_ABOVE_PLATE, SEATED_LATERAL, SEATED_TOL, TABLE_Z
from skillweave.tasks.gear.kinematics import SUBTASKS, GearSkillConfig

HEAD, WRIST = image_key("head"), image_key("wrist")


def finger_opening(obs: dict[str, np.ndarray]) -> float:
    """Mean per-finger opening (m) from the joint state."""
    s = np.asarray(obs[STATE], dtype=np.float64)
    return 0.5 * (s[14] - s[15])


def holding(obs: dict[str, np.ndarray], cfg: GearSkillConfig | None = None) -> bool:
    """Whether the hub is held: the fingers stopped at the hub's width and the gear is off the table."""
    cfg = cfg or GearSkillConfig()
    w = finger_opening(obs)
    return bool(cfg.hold_min < w < cfg.hold_max and obs["gear_pose"][2] > TABLE_Z + 0.01)


def gear_near_peg(obs: dict[str, np.ndarray], radius: float = 0.03, height: float = 0.06) -> bool:
    """The gear is within ``radius`` of the peg axis and less than ``height`` above the peg tip."""
    g, p = np.asarray(obs["gear_pose"][:3]), np.asarray(obs["peg_pose"][:3])
    return bool(np.linalg.norm(g[:2] - p[:2]) < radius and g[2] - p[2] < height)


def seated(obs: dict[str, np.ndarray]) -> bool:
    """The gear is low on the peg (the environment's success test, from the pose estimates)."""
    g, p = np.asarray(obs["gear_pose"][:3]), np.asarray(obs["peg_pose"][:3])
    plate_top = p[2] - PEG_TOP_ABOVE_PLATE
    return bool(np.linalg.norm(g[:2] - p[:2]) < SEATED_LATERAL and g[2] < plate_top + SEATED_TOL)


def subtask_success(task: str, obs: dict[str, np.ndarray], cfg: GearSkillConfig | None = None) -> bool:
    """Whether a sub-task achieved its goal (Table 2's per-sub-task success)."""
    cfg = cfg or GearSkillConfig()
    if task == "pick":
        return holding(obs, cfg) and obs["gear_pose"][2] > TABLE_Z + 0.05
    if task == "move":
        return holding(obs, cfg) and gear_near_peg(obs, radius=0.03)
    if task == "insert":
        return seated(obs)
    raise InvalidInputError(f"unknown sub-task {task!r}")


# -- Table 2's trials: every method starts a sub-task from the same state --------------------------------
def start_state(env: Any, seed: int, task: str, library: Mapping[str, Any]) -> tuple[dict[str, np.ndarray], bool]:
    """Start state of a sub-task trial: reset(seed), then MP pick (and MP move) for the later sub-tasks;
    ``False`` when one of those could not start."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for prev in SUBTASKS[: SUBTASKS.index(task)]:
        sk = library[f"MP_{prev}"]
        if not sk.can_start(obs):
            return obs, False
        obs, *_ = run_activation(sk, env, obs, rng, 300)
    return obs, True


def subtask_trial(env: Any, library: Mapping[str, Any], method: str, task: str, seed: int,
                  rng: np.random.Generator, max_steps: int = 200) -> dict[str, Any]:
    """One sub-task alone (Table 2's pick / move / insert columns), with the grasp offset it ended with."""
    obs, ok = start_state(env, seed, task, library)
    sk = library[f"{method}_{task}"]
    if not ok or not sk.can_start(obs):
        out: dict[str, Any] = {"success": False, "status": "not applicable", "steps": 0}
    else:
        obs, *_ = run_activation(sk, env, obs, rng, max_steps)
        res = sk.result()
        out = {"success": subtask_success(task, obs), "status": res.status.value, "steps": res.steps,
               "message": res.message}
    out["grasp_offset_mm"] = (env.grasp_offset() * 1000).tolist()
    return out


def full_trial(env: Any, library: Mapping[str, Any], method: str, seed: int, rng: np.random.Generator,
               max_steps: int = 200) -> dict[str, Any]:
    """One method's own pick → move → insert from reset(seed) (Table 2's full column)."""
    obs, _ = env.reset(seed=seed)
    seq, status = [], []
    for t in SUBTASKS:
        sk = library[f"{method}_{t}"]
        if not sk.can_start(obs):
            status.append(f"{t}: not applicable")
            break
        obs, *_ = run_activation(sk, env, obs, rng, max_steps)
        seq.append(sk.name)
        status.append(sk.result().status.value)
    return {"success": bool(env.inserted()), "sequence": seq, "status": status}


def composed_trial(composer: Any, env: Any, seed: int, record: bool = False) -> dict[str, Any]:
    """One composed run from reset(seed): success, the chosen sequence, faults, per-decision scores and
    timing, and the activations that made no progress (``wasted``: the goal score did not rise, or a skill
    was re-selected right after it ended without success). ``record`` adds the frames and the trace."""
    from skillweave.compose.diagnostics import wasted_activations

    wrapped = FrameRecorder(env) if record else env
    trace = composer.run(wrapped, seed=seed)
    out = {"success": bool(trace.success), "sequence": [d.chosen for d in trace.decisions if d.chosen],
           "faults": trace.faults, "stop_reason": trace.stop_reason, "scores": [d.scores for d in trace.decisions],
           "decide_ms": [d.decide_ms for d in trace.decisions],
           "wasted": wasted_activations(trace, composer.scorer, repeats=True)}
    if record:
        out["frames_head"] = np.stack([o[HEAD] for o in wrapped.frames])
        out["frames_wrist"] = np.stack([o[WRIST] for o in wrapped.frames])
        out["trace"] = trace.to_dict()
    return out


# -- tables -----------------------------------------------------------------------------------------------
def success_rate(rows: Sequence[Mapping[str, Any]]) -> float | None:
    return float(np.mean([r["success"] for r in rows])) if rows else None


def reached(row: Mapping[str, Any], task: str) -> bool:
    """A composed run got past ``task``: it went on to a later sub-task's skill."""
    later = SUBTASKS[SUBTASKS.index(task) + 1 :]
    return any(s.endswith(tuple(later)) for s in row.get("sequence", []))


def composed_row(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Table 2's composed row: full success with its Wilson interval, and per sub-task whether it got past."""
    k = sum(bool(r["success"]) for r in rows)
    row: dict[str, Any] = {"full": success_rate(rows), "wilson95": list(wilson_interval(k, len(rows))),
                           "trials": len(rows)}
    for t in SUBTASKS:
        row[t] = success_rate([{"success": r["success"] or reached(r, t)} for r in rows])
    return row


def method_rows(rows: Sequence[Mapping[str, Any]], methods: Sequence[str]) -> dict[str, dict[str, float | None]]:
    """Table 2's per-method rows from 'subtask' and 'full' trial rows."""
    table: dict[str, dict[str, float | None]] = {}
    for meth in methods:
        table[meth] = {t: success_rate([r for r in rows if r["kind"] == "subtask" and r["method"] == meth
                                        and r["task"] == t]) for t in SUBTASKS}
        table[meth]["full"] = success_rate([r for r in rows if r["kind"] == "full" and r["method"] == meth])
    return table


def shield_violations(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, int]]:
    """Table 2's "*": trials the safety shield stopped, per method and sub-task."""
    out: dict[str, dict[str, int]] = {}
    for r in rows:
        st = r.get("status")
        if st == "violation" or (isinstance(st, list) and "violation" in st):
            out.setdefault(r["method"], {}).setdefault(r["task"], 0)
            out[r["method"]][r["task"]] += 1
    return out


def agreement(rows: Sequence[Mapping[str, Any]]) -> float | None:
    n = sum(r["decisions"] for r in rows)
    return sum(r["agreements"] for r in rows) / n if n else None


def selection_summary(rows: Sequence[Mapping[str, Any]], by_seed: Mapping[Any, Sequence[Mapping[str, Any]]]) -> dict:
    """Decision agreement (pooled and per training seed), per-skill outcome calibration weighted by probes,
    and the first disagreements, from 'selection' trial rows."""
    calib: dict[str, dict[str, Any]] = {}
    fields = ("predicted_failure", "observed_failure", "end_error", "copy_last_error")
    for r in rows:
        for n, c in r["per_skill"].items():
            acc = calib.setdefault(n, {"probes": 0, **{f: [] for f in fields}})
            acc["probes"] += c["probes"]
            for f in fields:
                if c[f] is not None:
                    acc[f] += [c[f]] * c["probes"]
    return {
        "decision_agreement": agreement(rows),
        "decisions": sum(r["decisions"] for r in rows),
        "per_training_seed": {k: agreement(v) for k, v in by_seed.items()},
        "per_skill": {n: {k: (float(np.mean(v)) if v else None) if isinstance(v, list) else v for k, v in a.items()}
                      for n, a in calib.items()},
        "disagreements": [d for r in rows for d in r["disagreements"]][:20],
    }


def sequence_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How often the composed runs chose MP pick → MP move → CNN insert first, and decision time."""
    seqs = [r["sequence"] for r in rows]
    expected = ["MP_pick", "MP_move", "CNN_insert"]
    return {
        "composed_sequences": seqs,
        "composed_faults": [r["faults"] for r in rows],
        "sequence_starts_pick_move_cnn_insert": float(np.mean(
            [len(s) >= 3 and s[0].endswith("_pick") and s[1].endswith("_move") and s[2] == "CNN_insert"
             for s in seqs])) if seqs else None,
        "sequence_starts_mp_mp_cnn": float(np.mean([s[:3] == expected for s in seqs])) if seqs else None,
        "decide_ms_median": float(np.median([t for r in rows for t in r["decide_ms"]])) if rows else None,
    }


def wasted_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Wasted activations of composed runs: per run (mean), total, and the runs' success and activations."""
    if not rows:
        return {"mean": None, "total": 0, "trials": 0, "success_rate": None, "activations_mean": None}
    w = [r["wasted"] for r in rows]
    return {"mean": float(np.mean(w)), "total": int(np.sum(w)), "trials": len(rows),
            "success_rate": success_rate(rows), "activations_mean": float(np.mean([len(r["sequence"]) for r in rows]))}
