"""The StageTask's scripted demonstrator (privileged: it sees the slot) and the demonstration sets the
learned-composition reproduction trains on: full-task demonstrations, insertion demonstrations for the
behaviour-cloned policy and transport paths for the DMPs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from skillweave.core.episode import Episode
from skillweave.tasks.stage.env import IMAGE_KEY, NOMINAL_SLOT, STATE_KEY, StageTaskConfig, StageTaskEnv


@dataclass(frozen=True)
class DemonstratorConfig:
    """Scripted demonstrator: per-stage speed fractions drawn from ``speed_range`` and random pauses,
    so demonstrations of the same task have different lengths and are not time-aligned.

    Args:
        arc_height: the transport path bulges this far above the straight line (the DMP learns the shape).
        pause_prob: per-step probability of a pause of 1-4 idle frames.
    """

    speed_range: tuple[float, float] = (0.35, 1.0)
    arc_height: float = 0.15
    pause_prob: float = 0.04


def transport_waypoints(start: np.ndarray, goal: np.ndarray, arc_height: float, n: int) -> np.ndarray:
    """The demonstrated transport path: an arc from ``start`` to ``goal``, shape (n, 2)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    line = start + s * (goal - start)
    return line + np.array([0.0, arc_height]) * np.sin(np.pi * s)


def demonstrate(
    env: StageTaskEnv,
    rng: np.random.Generator,
    config: DemonstratorConfig | None = None,
    seed: int | None = None,
    stages: tuple[str, ...] = ("reach", "transport", "insert"),
    options: dict[str, Any] | None = None,
) -> Episode:
    """Run the scripted demonstrator (privileged: it sees the slot) and record an :class:`Episode`.

    Features: ``observation.state``, ``observation.images.top``, ``action`` (the action taken at each
    frame; the final frame repeats a zero action), ``stage`` (0 reach, 1 transport, 2 insert).
    """
    cfg = config or DemonstratorConfig()
    obs, _ = env.reset(seed=seed, options=options)
    e = env
    v = env.config.max_speed
    frames: list[dict[str, np.ndarray]] = []

    def record(action: np.ndarray, stage: int) -> bool:
        nonlocal obs
        frames.append(
            {
                STATE_KEY: obs[STATE_KEY],
                IMAGE_KEY: obs[IMAGE_KEY],
                "action": action.astype(np.float32),
                "stage": np.array(stage, np.int64),
            }
        )
        obs, _, term, trunc, _ = env.step(action)
        return term or trunc

    def go(target: np.ndarray, speed: float, grip: float, stage: int) -> bool:
        while True:
            d = target - e.gripper
            if np.abs(d).max() < 1e-6:
                return False
            if rng.random() < cfg.pause_prob:
                for _ in range(int(rng.integers(1, 5))):
                    if record(np.array([0.0, 0.0, grip]), stage):
                        return True
            step = d / max(np.abs(d).max(), 1e-9) * min(np.abs(d).max(), speed * v)
            if record(np.array([*(step / v), grip]), stage):
                return True

    done = False
    if "reach" in stages and not done:
        done = go(e.block.copy(), rng.uniform(*cfg.speed_range), 1.0, 0)
        done = done or record(np.array([0.0, 0.0, 1.0]), 0)  # grasp
    if "transport" in stages and not done:
        speed = rng.uniform(*cfg.speed_range)
        path = transport_waypoints(e.gripper.copy(), NOMINAL_SLOT, cfg.arc_height, 12)[1:]
        for wp in path:
            done = go(wp, speed, 1.0, 1)
            if done:
                break
    if "insert" in stages and not done:
        done = go(e.slot.copy(), rng.uniform(*cfg.speed_range), 1.0, 2)
    frames.append(
        {
            STATE_KEY: obs[STATE_KEY],
            IMAGE_KEY: obs[IMAGE_KEY],
            "action": np.zeros(3, np.float32),
            "stage": np.array(frames[-1]["stage"] if frames else 0),
        }
    )
    feats = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    return Episode(
        feats,
        {"seed": seed, "success": bool(np.abs(e.block - e.slot).max() < env.config.tolerance), "slot": e.slot.tolist()},
    )


def demonstrations(env_config: StageTaskConfig, rng: np.random.Generator, n: int, seed0: int) -> list[Episode]:
    """``n`` full-task demonstrations on resets ``seed0``, ``seed0 + 1``, ..."""
    env = StageTaskEnv(env_config)
    return [demonstrate(env, rng, seed=seed0 + i) for i in range(n)]


def insertion_episodes(env_config: StageTaskConfig, rng: np.random.Generator, n: int,
                       seed0: int = 50_000) -> list[Episode]:
    """Insertion demonstrations from around the nominal slot (where the transport DMP ends): image and
    the 2-D velocity action, for behaviour cloning."""
    env = StageTaskEnv(env_config)
    out = []
    demo_cfg = DemonstratorConfig(speed_range=(0.6, 1.0), pause_prob=0.0)
    for i in range(n):
        env.reset(seed=seed0 + i)
        g = NOMINAL_SLOT + rng.uniform(-0.1, 0.1, 2)
        state = {"gripper": g, "block": g, "slot": env.slot.copy(), "held": True}
        ep = demonstrate(env, rng, demo_cfg, stages=("insert",), options={"state": state})
        if len(ep) > 1:
            out.append(Episode({IMAGE_KEY: ep[IMAGE_KEY][:-1], "action": ep["action"][:-1, :2]}))
    return out


def transport_paths(env_config: StageTaskConfig, rng: np.random.Generator, n: int,
                    seed0: int = 60_000) -> list[np.ndarray]:
    """The gripper's demonstrated transport paths, each (T_i, 2) ending at the nominal slot (DMP data)."""
    env = StageTaskEnv(env_config)
    trajs = []
    for i in range(n):
        ep = demonstrate(env, rng, DemonstratorConfig(pause_prob=0.0), seed=seed0 + i)
        st = ep[STATE_KEY][ep["stage"] == 1][:, :2]
        trajs.append(np.concatenate([st, [NOMINAL_SLOT]]))
    return trajs
