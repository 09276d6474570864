"""Issue 21 part 1: lookahead over skill sequences on the detour task, where greedy Eq. 10 fails by construction.

``skillweave reproduce sequence-planning [--quick]`` learns a GSE from 5 demonstrations and one outcome model
per skill from ``collect_activations`` rollouts (design seeds), then composes on held-out evaluation seeds
with greedy Eq. 10, beam search and MCTS at depths 1-4, each also with progress-aware selection
(``ComposerConfig.stall_penalty``, and the blunter ``stall_cooldown``), and measures wasted activations with and
without it on the detour and on the KeyDoor grid. Writes ``sequence-planning.json`` and ``sequence-planning.png``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.planning import BeamPlanner, MCTSPlanner
from skillweave.core.results import SeedSplit, wilson_interval, write_results
from skillweave.sweep import SweepBackend
from skillweave.tasks.detour import DetourEnv
from skillweave.tasks.detour import learn as detour_learn
from skillweave.tasks.detour.metrics import repeated_stalls, wasted_activations
from skillweave.tasks.keydoor import KeyDoorEnv
from skillweave.tasks.keydoor import learn as keydoor_learn

NAME = "sequence-planning"


@dataclass(frozen=True)
class Config:
    """Settings (defaults: the full run)."""

    n_demos: int = 5
    n_collect: int = 150  # collection episodes (design seeds)
    collect_epsilon: float = 0.5
    model: str = "retrieval"  # outcome models: "retrieval" (nearest recorded activation) or "mlp"
    retrieval_k: int = 1
    outcome_epochs: int = 150
    gse_epochs: int = 300
    eval_seeds: int = 100
    depths: tuple[int, ...] = (1, 2, 3, 4)
    planner_depth: int = 3
    n_samples: int = 8
    max_activations: int = 15
    stall_cooldown: int = 2
    stall_penalty: float = 0.5  # progress-aware selection, per plateau state near a predicted end (G units)
    stall_radius: float = 1.0  # detour planning-state units (chosen on design seeds 5000-5029)
    keydoor_radius: float = 0.05  # KeyDoor planning-state units: the same cell and flags
    keydoor_eval_seeds: int = 100
    timing_repeats: int = 10
    cooldown_sweep: tuple[int, ...] = (1, 4, 8)
    exhaustive_depths: tuple[int, ...] = (2, 3)  # ComposerConfig.lookahead timed for scale
    seed: int = 0
    quick: bool = False

    @property
    def design_seeds(self) -> tuple[int, ...]:
        return tuple(sorted({s for v in design_seeds(self).values() for s in v}))


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    cfg = Config()
    if quick:
        cfg = replace(cfg, eval_seeds=30, depths=(1, 2, 3), quick=True)
    if seeds is not None:
        cfg = replace(cfg, eval_seeds=seeds)
    return cfg


def design_seeds(cfg: Config) -> dict[str, list[int]]:
    """Seeds the models learn from: demonstrations and rollout collection (disjoint from evaluation)."""
    return {"demonstrations": list(range(cfg.seed, cfg.seed + cfg.n_demos)),
            "collection": list(range(cfg.seed + 100, cfg.seed + 100 + cfg.n_collect)),
            "design_checks": list(range(5000, 5030)),  # stall_penalty / stall_radius chosen on these
            "keydoor_demonstrations": list(range(5)), "keydoor_collection": list(range(2000, 2200)),
            "keydoor_design_checks": [*range(5000, 5050), *range(110_000, 110_100)]}  # 110000+: see docs


def evaluation_seeds(cfg: Config) -> list[int]:
    return list(range(cfg.seed + 10_000, cfg.seed + 10_000 + cfg.eval_seeds))


def keydoor_evaluation_seeds(cfg: Config) -> list[int]:
    return list(range(120_000, 120_000 + cfg.keydoor_eval_seeds))


def seed_split(cfg: Config) -> SeedSplit:
    return SeedSplit(cfg.design_seeds, tuple(evaluation_seeds(cfg) + keydoor_evaluation_seeds(cfg)),
                     note="detour start seeds 10000+, KeyDoor layout seeds 120000+ (design seeds per task)")


def learn_models(cfg: Config) -> dict[str, Any]:
    """The detour's GSE, outcome models and initiation sets (design seeds, :mod:`skillweave.tasks.detour.learn`)."""
    seeds = design_seeds(cfg)
    return detour_learn.learn_models(seeds["demonstrations"], seeds["collection"], model=cfg.model,
                                     retrieval_k=cfg.retrieval_k, epsilon=cfg.collect_epsilon,
                                     gse_epochs=cfg.gse_epochs, outcome_epochs=cfg.outcome_epochs, seed=cfg.seed)


def composer_config(cfg: Config, stall: bool = False, progress: bool = False, lookahead: int = 1,
                    radius: float | None = None) -> ComposerConfig:
    """The detour's composer settings; ``stall``: ``stall_cooldown``; ``progress``: ``stall_penalty``."""
    return ComposerConfig(horizon=1, n_samples=cfg.n_samples, max_activations=cfg.max_activations,
                          max_steps_per_activation=20, no_applicable="stop", lookahead=lookahead,
                          stall_cooldown=cfg.stall_cooldown if stall else None, stall_tolerance=1e-3,
                          stall_penalty=cfg.stall_penalty if progress else None,
                          stall_radius=cfg.stall_radius if radius is None else radius)


def make_composer(models: dict[str, Any], cfg: Config, planner: Any = None, stall: bool = False,
                  lookahead: int = 1, progress: bool = False) -> Composer:
    return detour_learn.make_composer(models, composer_config(cfg, stall, progress, lookahead), planner)


def evaluate(composer: Composer, seeds: list[int], scorer: Any, env: Any = None) -> dict[str, Any]:
    """Success, wasted activations (and repeated stalls), decision time and search size over ``seeds``;
    ``env``: the environment the composer's skills act in (``None``: a fresh detour per episode)."""
    ok, wasted, repeats, acts, ms, nodes = [], [], [], [], [], []
    for s in seeds:
        decs: list[Any] = []
        tr = composer.run(env or DetourEnv(), seed=s, observer=lambda d, *_, out=decs: out.append(d))
        ok.append(bool(tr.success))
        wasted.append(wasted_activations(tr, scorer))
        repeats.append(repeated_stalls(tr, scorer))
        acts.append(tr.n_activations)
        ms += [1000.0 * d.seconds for d in decs]
        nodes += [d.plan.nodes if d.plan is not None else sum(v is not None for v in d.scores.values()) for d in decs]
    k = int(sum(ok))
    lo, hi = wilson_interval(k, len(seeds))
    return {"success_rate": k / len(seeds), "successes": k, "n": len(seeds), "wilson_95": [lo, hi],
            "wasted_activations_mean": float(np.mean(wasted)), "wasted_activations_total": int(np.sum(wasted)),
            "repeated_stalls_mean": float(np.mean(repeats)),
            "activations_mean": float(np.mean(acts)), "decision_ms_median": float(np.median(ms)),
            "decision_ms_p95": float(np.percentile(ms, 95)), "nodes_mean": float(np.mean(nodes)),
            "nodes_max": int(np.max(nodes))}


def time_decisions(models: dict[str, Any], cfg: Config, planner: Any, repeats: int,
                   lookahead: int = 1) -> dict[str, float]:
    """Decision time at the detour's fixed timing states (:func:`skillweave.tasks.detour.learn.time_decisions`)."""
    return detour_learn.time_decisions(make_composer(models, cfg, planner, lookahead=lookahead), repeats, cfg.seed)


ARMS = {"without_progress": {}, "with_progress": {"progress": True}, "stall_cooldown": {"stall": True}}
WASTED = ("wasted: an activation after which the learned G had not risen by more than 1e-3 over G at its start "
          "(the final, goal-reaching one excepted); repeated stall: one that re-selects the skill whose previous "
          "activation in the episode was wasted. Means per episode on held-out seeds.")


def progress_arms(models: dict[str, Any], kd: dict[str, Any], cfg: Config, planner: Any) -> dict[str, Any]:
    """Greedy or ``planner`` without / with progress-aware selection (and with ``stall_cooldown``) on the
    detour and on KeyDoor, held-out seeds."""
    env = KeyDoorEnv()
    kd_cc = replace(keydoor_learn.KEYDOOR_COMPOSER, stall_tolerance=1e-3)
    out: dict[str, Any] = {"detour": {}, "keydoor": {}}
    for arm, kw in ARMS.items():
        out["detour"][arm] = evaluate(make_composer(models, cfg, planner, **kw), evaluation_seeds(cfg), models["gse"])
        kc = replace(kd_cc, stall_cooldown=cfg.stall_cooldown if kw.get("stall") else None,
                     stall_penalty=cfg.stall_penalty if kw.get("progress") else None, stall_radius=cfg.keydoor_radius)
        out["keydoor"][arm] = evaluate(keydoor_learn.make_composer(kd, env, kc, planner),
                                       keydoor_evaluation_seeds(cfg), kd["scorer"], env)
    return out


def _search(per_depth: dict[str, Any], timing: dict[str, Any], depth: int) -> dict[str, Any]:
    return {**per_depth[str(depth)], "depth": depth,
            "decision_ms": {d: r["median_ms"] for d, r in timing.items()},
            "decision_cpu_ms": {d: r["cpu_ms_median"] for d, r in timing.items()},
            "decision_ms_in_episodes": {d: r["decision_ms_median"] for d, r in per_depth.items()},
            "nodes": {d: r["nodes_mean"] for d, r in per_depth.items()},
            "success_rate_per_depth": {d: r["success_rate"] for d, r in per_depth.items()}}


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg, t0 = config, time.perf_counter()
    models = learn_models(cfg)
    ds = design_seeds(cfg)
    kd = keydoor_learn.learn_models(ds["keydoor_demonstrations"], ds["keydoor_collection"], seed=cfg.seed)
    durations = {"learn": time.perf_counter() - t0}
    ev, gse = evaluation_seeds(cfg), models["gse"]
    per_depth: dict[str, dict[str, Any]] = {"beam": {}, "mcts": {}}
    for d in cfg.depths:
        per_depth["beam"][str(d)] = evaluate(make_composer(models, cfg, BeamPlanner(depth=d)), ev, gse)
        per_depth["mcts"][str(d)] = evaluate(make_composer(models, cfg, MCTSPlanner(depth=d)), ev, gse)
    sweep = {str(k): evaluate(make_composer(models, replace(cfg, stall_cooldown=k), stall=True), ev, gse)
             for k in cfg.cooldown_sweep}
    progress = {"greedy": progress_arms(models, kd, cfg, None),
                "planner": progress_arms(models, kd, cfg, BeamPlanner(depth=cfg.planner_depth))}
    exhaustive2 = evaluate(make_composer(models, cfg, lookahead=2), ev, gse)
    durations["evaluate"] = time.perf_counter() - t0 - durations["learn"]
    t1 = time.perf_counter()
    timing = {k: {str(d): time_decisions(models, cfg, cls(depth=d), cfg.timing_repeats) for d in cfg.depths}
              for k, cls in (("beam", BeamPlanner), ("mcts", MCTSPlanner))}
    # the composer's exhaustive lookahead (every skill, lookahead_samples each, at every level) for scale
    timing["exhaustive"] = {str(d): time_decisions(models, cfg, None, 2, lookahead=d) for d in cfg.exhaustive_depths}
    durations["timing"] = time.perf_counter() - t1
    results = {
        "task": "detour (tasks/detour): 9 skills (8 compass moves + dock); a pocket on the straight line",
        "greedy": progress["greedy"]["detour"]["without_progress"],
        "planner": {**_search(per_depth["beam"], timing["beam"], cfg.planner_depth), "kind": "beam"},
        "mcts": _search(per_depth["mcts"], timing["mcts"], cfg.planner_depth),
        "per_depth": per_depth,
        "timing": {**timing, "states": [list(t) for t in detour_learn.TIMING_STATES], "repeats": cfg.timing_repeats,
                   "threads": 1, "note": "wall clock of Composer.decide on a shared machine (min_ms is the least "
                                         "disturbed by other load) and its CPU time (cpu_ms_median)"},
        "exhaustive_depth2": exhaustive2,
        "wasted_activations": {
            **{k: {arm: {task: v[task][arm]["wasted_activations_mean"] for task in v} for arm in ARMS}
               for k, v in progress.items()},
            "definition": WASTED, "progress_aware": f"ComposerConfig.stall_penalty={cfg.stall_penalty}, stall_radius"
            f" {cfg.stall_radius} (detour) / {cfg.keydoor_radius} (KeyDoor); stall_cooldown={cfg.stall_cooldown}"},
        "progress_aware": progress,
        "stall_cooldown": {"cooldown": cfg.stall_cooldown,
                           "greedy_sweep": {k: {q: v[q] for q in ("success_rate", "wasted_activations_mean",
                                                                   "activations_mean")} for k, v in sweep.items()}},
        "seeds": {**seed_split(cfg).to_json(), "design_by_use": design_seeds(cfg),
                  "keydoor_evaluation": keydoor_evaluation_seeds(cfg)},
        "training": {"activations_per_skill": models["activations"], "keydoor_activations": kd["activations"]},
    }
    durations["total"] = time.perf_counter() - t0
    write_results(out_dir, NAME, results, config=cfg, durations=durations, backend=backend.kind)
    _plot(results, out_dir / f"{NAME}.png")
    _print(results)
    return results


def _plot(r: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4.2))
    pa = r["progress_aware"]["greedy"]["detour"]
    rows = [("greedy Eq. 10", pa["without_progress"]), ("greedy + cooldown", pa["stall_cooldown"]),
            ("greedy + progress", pa["with_progress"])]
    rows += [(f"{k} d={d}", v) for k in ("beam", "mcts") for d, v in r["per_depth"][k].items() if d != "1"]
    vals = [v["success_rate"] for _, v in rows]
    err = np.array([[v["success_rate"] - v["wilson_95"][0], v["wilson_95"][1] - v["success_rate"]] for _, v in rows]).T
    colours = ["tab:gray"] * 2 + ["tab:green"] + ["tab:blue"] * (len(rows) - 3)
    a.barh([n for n, _ in rows], vals, xerr=err, color=colours)
    a.set_xlim(0, 1.05)
    a.set_xlabel(f"success rate on {r['greedy']['n']} held-out seeds (95% Wilson)")
    a.set_title("detour task: success per selection rule")
    for k, col in (("beam", "tab:blue"), ("mcts", "tab:orange")):
        ds = sorted(r["timing"][k], key=int)
        b.plot([int(d) for d in ds], [r["timing"][k][d]["median_ms"] for d in ds], "o-", color=col,
               label=f"{k} (median)")
        b.plot([int(d) for d in ds], [r["timing"][k][d]["min_ms"] for d in ds], "--", color=col, alpha=0.5,
               label=f"{k} (min)")
    b.set_xticks([int(d) for d in ds])
    b.axhline(50, color="tab:red", linestyle=":", label="target 50 ms")
    b.set(xlabel="depth (skills)", ylabel="decision time [ms]", yscale="log",
          title="decision time per depth, 9 skills, one thread")
    b.legend(fontsize=8)
    w = r["wasted_activations"]
    groups = [f"{task}\n{sel}" for task in ("detour", "keydoor") for sel in ("greedy", "planner")]
    for i, arm in enumerate(ARMS):
        c.bar(np.arange(4) + 0.27 * (i - 1), [w[sel][arm][task] for task in ("detour", "keydoor")
                                              for sel in ("greedy", "planner")], 0.27, label=arm.replace("_", " "))
    c.set_xticks(np.arange(4), groups)
    c.set(ylabel="wasted activations / episode", title="progress-aware selection (held-out seeds)")
    c.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _print(r: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="sequence planning (held-out seeds)")
    for col in ("task", "method", "success", "95% CI", "wasted / ep", "repeated stalls / ep", "ms / decision"):
        t.add_column(col)
    for sel, tasks in r["progress_aware"].items():
        for task, arms in tasks.items():
            for arm, v in arms.items():
                t.add_row(task, f"{sel}, {arm}", f"{v['success_rate']:.2f}",
                          f"{v['wilson_95'][0]:.2f}-{v['wilson_95'][1]:.2f}", f"{v['wasted_activations_mean']:.2f}",
                          f"{v['repeated_stalls_mean']:.2f}", f"{v['decision_ms_median']:.1f}")
    for k in ("beam", "mcts"):
        for d, v in r["per_depth"][k].items():
            t.add_row("detour", f"{k} depth {d}", f"{v['success_rate']:.2f}",
                      f"{v['wilson_95'][0]:.2f}-{v['wilson_95'][1]:.2f}", f"{v['wasted_activations_mean']:.2f}",
                      f"{v['repeated_stalls_mean']:.2f}", f"{r['timing'][k][d]['median_ms']:.1f}")
    Console().print(t)
