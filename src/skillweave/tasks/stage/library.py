"""The StageTask's skill library (planner, DMPs, behaviour-cloned image policy), each skill's own start
states and rollouts (the data its dynamics model is fitted on).

The library: a planner reaches the block, a DMP transports it to the nominal slot, a CNN policy inserts
it into the (offset) slot, and two distractors: a DMP that carries the block back (retreat) and a
planner that returns the gripper home (with the block if held).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.compose import run_activation
from skillweave.core.skill import Skill
from skillweave.dynamics import MLPDynamics
from skillweave.envs.recording import FrameRecorder
from skillweave.skills.dmp import DMPModel, DMPSkill
from skillweave.skills.neural import NeuralPolicy, NeuralSkill
from skillweave.skills.planner import WaypointPlannerSkill
from skillweave.tasks.stage.env import IMAGE_KEY, NOMINAL_SLOT, STATE_KEY, StageTaskConfig, StageTaskEnv

HOME_POINT = np.array([0.15, 0.15])
SKILL_NAMES = ("planner_reach", "dmp_transport", "cnn_insert", "dmp_retreat", "planner_home")


@dataclass(frozen=True)
class LibraryConfig:
    """Domains and caps of the library's skills.

    Args:
        goal_margin: a skill started within this distance (∞-norm) of its own goal has nothing to do, so
            its initiation set excludes that region.
        insert_domain: the CNN insert starts only with the block held within this distance of the slot.
        insert_max_steps: the CNN insert's own step cap.
    """

    goal_margin: float = 0.05
    insert_domain: float = 0.2
    insert_max_steps: int = 30


def held(s: dict[str, np.ndarray]) -> bool:
    """Whether the gripper holds the block in shared state ``s``."""
    return bool(s[STATE_KEY][4] > 0.5)


def velocity_action(speed: float):
    """``to_env_action`` of the position skills: a target point → the env's velocity + grip action."""

    def to_env(target: np.ndarray, shared: dict[str, np.ndarray]) -> np.ndarray:
        step = (np.asarray(target) - shared[STATE_KEY][:2]) / speed
        return np.array([*np.clip(step, -1, 1), 1.0], np.float32)

    return to_env


def make_library(models: Path, env_config: StageTaskConfig, cfg: LibraryConfig,
                 with_dynamics: bool = True) -> list[Skill]:
    """The five skills of :data:`SKILL_NAMES` from the checkpoints under ``models`` (``cnn_insert``,
    ``dmp_transport``, ``dmp_retreat`` and, ``with_dynamics``, ``dynamics/<skill name>``)."""
    v = env_config.max_speed
    to_env = velocity_action(v)
    dyn = {n: MLPDynamics.load(models / "dynamics" / n) if with_dynamics else None for n in SKILL_NAMES}
    policy = NeuralPolicy.load(models / "cnn_insert")
    retreat = DMPModel.load(models / "dmp_retreat")

    def away_from(goal: np.ndarray):
        return lambda s: bool(np.abs(s[STATE_KEY][:2] - goal).max() > cfg.goal_margin)

    return [
        WaypointPlannerSkill("planner_reach", 2, lambda s: s[STATE_KEY][2:4], v, dims=[0, 1], to_env=to_env,
                             can_start=lambda s: not held(s), done=held, dynamics=dyn["planner_reach"]),
        DMPSkill("dmp_transport", DMPModel.load(models / "dmp_transport"), goal=NOMINAL_SLOT, dims=[0, 1],
                 to_env=to_env, dynamics=dyn["dmp_transport"],
                 can_start=lambda s: held(s) and away_from(NOMINAL_SLOT)(s)),
        NeuralSkill("cnn_insert", policy, -1.0, 1.0, to_env=lambda a, s: np.array([a[0], a[1], 1.0], np.float32),
                    can_start=lambda s: held(s) and np.abs(s[STATE_KEY][:2] - NOMINAL_SLOT).max() < cfg.insert_domain,
                    max_steps=cfg.insert_max_steps, dynamics=dyn["cnn_insert"]),
        DMPSkill("dmp_retreat", retreat, dims=[0, 1], to_env=to_env,
                 can_start=lambda s: held(s) and away_from(retreat.demo_goal)(s), dynamics=dyn["dmp_retreat"]),
        WaypointPlannerSkill("planner_home", 2, lambda s: HOME_POINT, v, dims=[0, 1], to_env=to_env,
                             can_start=away_from(HOME_POINT), dynamics=dyn["planner_home"]),
    ]


def skill_start(name: str, env: StageTaskEnv, rng: np.random.Generator, seed: int) -> dict[str, Any]:
    """A start state inside skill ``name``'s own domain (its rollouts train its dynamics)."""
    env.reset(seed=seed)
    s = env.get_state()
    if name == "planner_reach":
        return s
    if name in ("dmp_transport", "dmp_retreat") or (name == "planner_home" and rng.random() < 0.5):
        if name == "dmp_retreat" and rng.random() < 0.5:
            g = NOMINAL_SLOT + rng.uniform(-0.05, 0.05, 2)
        else:
            g = np.asarray(s["block"])
        return {**s, "gripper": g.tolist(), "block": g.tolist(), "held": True}
    if name == "cnn_insert":
        g = NOMINAL_SLOT + rng.uniform(-0.06, 0.06, 2)
        return {**s, "gripper": g.tolist(), "block": g.tolist(), "held": True}
    return s  # going home without the block


def skill_rollouts(skills: list[Skill], env_config: StageTaskConfig, counts: dict[str, int],
                   rng: np.random.Generator, max_steps: int, seed0: int = 70_000) -> dict[str, list[np.ndarray]]:
    """Images of each skill's own rollouts from :func:`skill_start` states, name -> list of (T_i, H, W, C);
    skill k's i-th rollout resets with seed ``seed0 + 1000 k + i``."""
    env = FrameRecorder(StageTaskEnv(env_config))
    out: dict[str, list[np.ndarray]] = {}
    for k, skill in enumerate(skills):
        seqs = []
        for i in range(counts[skill.name]):
            seed = seed0 + 1000 * k + i
            state = skill_start(skill.name, env.unwrapped, rng, seed)  # type: ignore[arg-type]
            obs, _ = env.reset(seed=seed, options={"state": state})
            run_activation(skill, env, obs, np.random.default_rng(seed), max_steps)
            seqs.append(np.stack([f[IMAGE_KEY] for f in env.frames]))
        out[skill.name] = seqs
    return out


def stride_transitions(seqs: list[np.ndarray], stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z_t, z_{min(t+stride, T-1)}) pairs over sequences (T_i, d) and the index of the next frame; the
    skill stays put after it ends. Shapes (N, d), (N, d), (N,)."""
    s, s1, idx = [], [], []
    offset = 0
    for z in seqs:
        t = np.arange(len(z))
        nxt = np.minimum(t + stride, len(z) - 1)
        s.append(z[t])
        s1.append(z[nxt])
        idx.append(offset + nxt)
        offset += len(z)
    return np.concatenate(s), np.concatenate(s1), np.concatenate(idx)
