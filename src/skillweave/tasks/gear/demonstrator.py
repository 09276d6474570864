"""The gear assembly's scripted demonstrator: teleoperation-like full-task demonstrations with images.

A demonstration is the same tray pick (so the demonstrations cover the physical grasp offsets), a straight
move with a teleoperator's joint jitter, and an insert that aligns the hole with the peg using the true
poses, then descends — recorded DART-style: the executed command carries a lateral perturbation, the label
is the expert's clean correction from the state reached, so the demonstrations contain recoveries. At the
end the demonstrator holds the seated gear still (phase ``seated``: not a BC target; it shapes the GSE's
progress labels, which then rise through the insertion and saturate only once the gear is seated).

Episodes carry ``observation.images.head`` / ``.wrist`` (uint8), ``observation.state`` (16,),
``action.delta`` (Δ joint targets + gripper, (8,)) and ``phase`` codes into ``metadata["phase_names"]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from skillweave.compose.composer import run_activation
from skillweave.core.episode import STATE, Episode
from skillweave.skills.plan import PlanningFailure, join_segments
from skillweave.tasks.gear.encoder import HEAD, WRIST
from skillweave.tasks.gear.kinematics import (
    SUBTASKS,
    GearKinematics,
    GearSkillConfig,
    insert_pos,
    plan_subtask,
)
from skillweave.tasks.gear.library import DELTA, mp_skill
from skillweave.tasks.gear.metrics import seated

PHASES = ("pick", "move", "insert", "seated")
PHASE = "phase"
FRAME_KEYS = (HEAD, WRIST, STATE, DELTA)  # the per-frame arrays policies and VAEs learn from


def expert_insert_action(kin: GearKinematics, obs: dict[str, np.ndarray], cfg: GearSkillConfig,
                         rng: np.random.Generator, noise: float = 0.0007, max_xy: float = 0.004,
                         dz: float = 0.004) -> np.ndarray:
    """The scripted (teleoperation-like) insert: align the hole with the peg, then descend; (8,) action.

    Uses the true gear and peg poses (a demonstrator sees the parts); jitter of ``noise`` m per tick.
    """
    q = np.asarray(obs[STATE][:7], dtype=np.float64)
    kin.sync(obs, attach=True)
    grip = kin.grip_pos(q)
    g, p = np.asarray(obs["gear_pose"][:3], float), np.asarray(obs["peg_pose"][:3], float)
    e = p[:2] - g[:2]
    n = np.linalg.norm(e)
    move = e if n < max_xy else e / n * max_xy
    target = grip.copy()
    target[:2] += move + rng.normal(0, noise, 2)
    floor = insert_pos(obs, cfg)[2]
    if n < 0.0015 or g[2] < p[2] - 0.003:
        target[2] = max(floor, grip[2] - dz)
    q_next = kin.ik(target, q)
    return np.concatenate([q_next, [1.0]])


class _Frames:
    """Frames of one demonstration: the observation, the Δ joint-target label and the phase."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def add(self, obs: dict[str, np.ndarray], action: np.ndarray, phase: str) -> None:
        q = np.asarray(obs[STATE][:7], np.float64)
        self.rows.append({HEAD: obs[HEAD], WRIST: obs[WRIST], STATE: obs[STATE].astype(np.float32),
                          DELTA: np.concatenate([action[:7] - q, action[7:]]).astype(np.float32),
                          PHASE: PHASES.index(phase)})

    def episode(self, **metadata: Any) -> Episode:
        feats = {k: np.stack([f[k] for f in self.rows]) for k in (*FRAME_KEYS, PHASE)}
        return Episode(feats, {**metadata, f"{PHASE}_names": list(PHASES)})


def demonstrate(env: Any, kin: GearKinematics, cfg: GearSkillConfig, seed: int, insert_noise: float = 0.0015,
                hold_steps: int = 40, jitter: float = 0.002, max_insert_steps: int = 45) -> Episode:
    """One scripted full-task demonstration from ``env.reset(seed=seed)``.

    Args:
        insert_noise: σ (m) of the perturbation executed in the insert (the labels are clean).
        hold_steps: steps the seated gear is held still at the end (none when it is not seated).
        jitter: σ (rad) of the teleoperator's joint jitter on pick and move.
    Returns:
        an :class:`Episode` with metadata ``seed`` and ``success`` (the gear ended inserted).
    """
    rng = np.random.default_rng(seed)
    obs = env.reset(seed=seed)[0]
    frames = _Frames()
    ok = True
    try:
        for task in ("pick", "move"):
            acts = join_segments(plan_subtask(kin, task, obs, cfg, use_planner=False))
            acts[:, :7] += rng.normal(0, jitter, (len(acts), 7))
            for a in acts:
                frames.add(obs, a, task)
                obs, *_ = env.step(a)
        for _ in range(max_insert_steps):
            if seated(obs):
                break
            label = expert_insert_action(kin, obs, cfg, rng, noise=0.0)
            a = expert_insert_action(kin, obs, cfg, rng, noise=insert_noise)
            frames.add(obs, label, "insert")
            obs, *_ = env.step(a)
    except PlanningFailure:
        ok = False
    hold = hold_steps if ok and seated(obs) else 0
    for _ in range(hold):
        a = np.concatenate([obs[STATE][:7], [1.0]])
        frames.add(obs, a, "seated")
        obs, *_ = env.step(a)
    # the last frame: the final state, holding still
    frames.add(obs, np.concatenate([obs[STATE][:7], [1.0]]), "seated" if hold else "insert")
    return frames.episode(seed=int(seed), success=bool(ok and env.inserted()))


def phase_episodes(demos: Sequence[Episode], phase: str | None, stride: int = 1) -> list[Episode]:
    """The :data:`FRAME_KEYS` of each demonstration's frames in ``phase`` (``None``: all), every
    ``stride``-th frame, as episodes (those with fewer than 2 such frames are left out)."""
    eps = []
    for d in demos:
        sel = np.ones(len(d), bool) if phase is None else d[PHASE] == PHASES.index(phase)
        sel &= np.arange(len(sel)) % stride == 0
        if sel.sum() < 2:
            continue
        eps.append(Episode({k: d[k][sel] for k in FRAME_KEYS}, {"seed": d.metadata["seed"]}))
    return eps


def mp_reference(kin: GearKinematics, task: str, obs: dict[str, np.ndarray], cfg: GearSkillConfig) -> np.ndarray:
    """The MP trajectory of a sub-task's first segment, start included: array, shape (K, 7), for DMPs."""
    segs = plan_subtask(kin, task, obs, cfg, use_planner=True)
    q = np.asarray(obs[STATE][:7], dtype=np.float64)
    return np.concatenate([q[None], segs[0][0]])


def mp_references(env: Any, kin: GearKinematics, cfg: GearSkillConfig, seed: int) -> dict[str, np.ndarray]:
    """The MP (RRT-Connect) trajectory of each sub-task's first segment on one seed, start included
    (task → (K, 7)), each sub-task run from where MP left the previous one: what the DMPs imitate.
    A sub-task that cannot be planned ends the list there."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out: dict[str, np.ndarray] = {}
    for task in SUBTASKS:
        try:
            out[task] = mp_reference(kin, task, obs, cfg)
        except Exception:
            return out
        sk = mp_skill(f"mp_{task}", task, kin, cfg)
        obs, *_ = run_activation(sk, env, obs, rng, 300)
    return out
