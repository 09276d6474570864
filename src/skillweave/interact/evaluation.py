"""Robustness rollouts of a learned policy under action disturbances (§5.5, Table 10).

A disturbance is a push: with probability ``probability`` at each step (while no push is under way) the
robot is displaced by ``length`` in a direction chosen by the task (Table 10: tangential to the current
target), executed in steps of at most ``max_step`` during which the policy does not act — the policy must
then recover from wherever the push left it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.interact.lfii import Observations, stack_observations


@dataclass(frozen=True)
class PushConfig:
    """Args:
    probability: chance per step that a push starts (thesis: frequency 0.1).
    length: total displacement of one push.
    max_step: displacement per step while pushed (the robot's step limit).
    """

    probability: float = 0.1
    length: float = 0.1
    max_step: float = 0.02

    def __post_init__(self) -> None:
        if not 0 <= self.probability <= 1 or self.length < 0 or self.max_step <= 0:
            raise InvalidInputError("PushConfig needs probability in [0, 1], length >= 0 and max_step > 0")


@dataclass
class Rollout:
    """Args:
    observations: stacked observations (T + 1, …) (a dict of arrays for dict observations).
    actions: executed actions (T, d_a).
    pushed: True for steps of a push, shape (T,).
    success: the env reported success.
    """

    observations: Observations
    actions: np.ndarray
    pushed: np.ndarray
    success: bool


def perturbed_rollout(
    env: gym.Env,
    act: Callable[[Any], np.ndarray],
    push_direction: Callable[[Any, np.random.Generator], np.ndarray],
    config: PushConfig,
    max_steps: int,
    seed: int,
    rng: np.random.Generator,
    reset_options: dict[str, Any] | None = None,
) -> Rollout:
    """Run ``act`` (one observation → action) from ``env.reset(seed=seed)`` with random pushes."""
    obs, _ = env.reset(seed=seed, options=reset_options)
    frames, actions, pushed = [obs], [], []
    left, direction, success = 0.0, None, False
    for _ in range(max_steps):
        if left <= 0 and config.length > 0 and rng.random() < config.probability:
            d = np.asarray(push_direction(obs, rng), dtype=np.float64)
            direction, left = d / max(np.linalg.norm(d), 1e-12), config.length
        if left > 0 and direction is not None:
            step = min(config.max_step, left)
            action, left = step * direction, left - step
            pushed.append(True)
        else:
            action = np.asarray(act(obs), dtype=np.float64)
            pushed.append(False)
        obs, _, terminated, truncated, info = env.step(action)
        frames.append(obs)
        actions.append(action)
        if terminated or truncated:
            success = bool(info.get("success", terminated))
            break
    return Rollout(stack_observations(frames), np.asarray(actions), np.asarray(pushed, dtype=bool), success)
