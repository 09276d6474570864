"""Composition on the 2-D navigation task: the planning state and the hand-built library (one skill per true
sub-goal), the reference the discovered library (``skills/discovery.py``) is compared with."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.skill import Skill
from skillweave.envs.navigation2d import NavigationTask


class NavigationEncoder:
    """Observation → planning state [x, y, n_visited] (float64)."""

    dim = 3

    def encode(self, observation: Any) -> np.ndarray:
        return np.asarray(observation, np.float64).reshape(-1)[:3].copy()


_OBS = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)


class GoToTarget(Skill):
    """Hand-built: head straight for target k at ``step`` per tick; applicable while k targets are visited,
    ends when the env counts target k (the visited count passes k)."""

    def __init__(self, k: int, task: NavigationTask, step: float = 0.1) -> None:
        super().__init__(f"go_to_target{k}", _OBS, gym.spaces.Box(-step, step, (2,), np.float64))
        self.k, self.target, self.step_len = k, np.asarray(task.targets[k], np.float64), float(step)

    def observe(self, shared_state: Any) -> np.ndarray:
        return np.asarray(shared_state, np.float64).reshape(3)

    def act(self, observation: np.ndarray) -> np.ndarray:
        d = self.target - observation[:2]
        n = float(np.linalg.norm(d))
        a = d if n <= self.step_len else d * (self.step_len / n)
        return np.clip(a, -self.step_len, self.step_len)

    def can_start(self, shared_state: Any) -> bool:
        return round(float(np.asarray(shared_state).reshape(-1)[2])) == self.k

    def termination(self, shared_state: Any) -> float:
        return 1.0 if float(np.asarray(shared_state).reshape(-1)[2]) > self.k + 0.5 else 0.0


def hand_built_library(task: NavigationTask | None = None, step: float = 0.1) -> list[Skill]:
    """go_to_target0 … go_to_target{n-1}: one skill per true sub-goal."""
    task = task or NavigationTask()
    return [GoToTarget(k, task, step) for k in range(task.n_targets)]
