"""Nine skills: eight compass moves of up to 4 units (each stops early at a wall) and a dock that drives
straight to the goal from within 2.5 of it. West (and north from the start) are the regressive skills:
they lower the goal score before the detour pays off."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.skill import Skill, SkillStatus
from skillweave.tasks.detour.env import GOAL, MAX_STEP, SIZE, free, move

DIRECTIONS = {"N": (0, 1), "NE": (1, 1), "E": (1, 0), "SE": (1, -1), "S": (0, -1), "SW": (-1, -1),
              "W": (-1, 0), "NW": (-1, 1)}
LENGTH = 4.0
DOCK_RADIUS = 2.5

_OBS = gym.spaces.Box(0.0, SIZE, (2,), np.float64)
_ACT = gym.spaces.Box(-MAX_STEP, MAX_STEP, (2,), np.float64)


class Move(Skill):
    """Move ``LENGTH`` along a compass direction; ends when done or when a step made no headway (blocked)."""

    def __init__(self, name: str) -> None:
        super().__init__(name, _OBS, _ACT)
        u = np.asarray(DIRECTIONS[name], np.float64)
        self.u = u / np.linalg.norm(u)
        self.start = np.zeros(2)
        self.prev = np.zeros(2)

    def observe(self, s: Any) -> np.ndarray:
        return np.asarray(s, np.float64)

    def on_selected(self, s: Any, rng: np.random.Generator) -> None:
        super().on_selected(s, rng)
        self.start = np.asarray(s, np.float64).copy()
        self.prev = self.start.copy()

    def act(self, o: np.ndarray) -> np.ndarray:
        left = LENGTH - float(np.linalg.norm(o - self.start))
        return self.u * float(np.clip(left, 0.0, MAX_STEP))

    def can_start(self, s: Any) -> bool:
        """Applicable where the first tenth of a unit in its direction is free."""
        p = np.asarray(s, np.float64)
        return free(p + 0.1 * self.u)

    def termination(self, s: Any) -> float:
        p = np.asarray(s, np.float64)
        blocked = float(np.linalg.norm(p - self.prev)) < 1e-9
        self.prev = p.copy()
        return 1.0 if blocked or np.linalg.norm(p - self.start) >= LENGTH - 1e-6 else 0.0


class Dock(Skill):
    """Drive straight to the goal; applicable within ``DOCK_RADIUS`` of it with a free straight line."""

    def __init__(self, name: str = "dock") -> None:
        super().__init__(name, _OBS, _ACT)

    def observe(self, s: Any) -> np.ndarray:
        return np.asarray(s, np.float64)

    def act(self, o: np.ndarray) -> np.ndarray:
        d = GOAL - o
        n = float(np.linalg.norm(d))
        return d if n <= MAX_STEP else d * (MAX_STEP / n)

    def can_start(self, s: Any) -> bool:
        p = np.asarray(s, np.float64)
        if np.linalg.norm(p - GOAL) >= DOCK_RADIUS:
            return False
        end = p
        for _ in range(8):
            end = move(end, GOAL - end if np.linalg.norm(GOAL - end) <= MAX_STEP else
                       (GOAL - end) * MAX_STEP / np.linalg.norm(GOAL - end))
        return bool(np.linalg.norm(end - GOAL) < 0.1)

    def termination(self, s: Any) -> float:
        if np.linalg.norm(np.asarray(s, np.float64) - GOAL) < 0.05:
            return 1.0
        return 0.0

    def step(self, s: Any) -> Any:
        if self.result().steps >= 12:
            self.finish(SkillStatus.FAILURE, "dock did not reach the goal")
        return super().step(s)


def make_library() -> list[Skill]:
    """The nine skills, in a fixed order: ties in Eq. 10 go to the first listed, so the dock comes first (a
    move that the models say may also pass through the goal ties with it at G = 1)."""
    return [Dock(), *(Move(n) for n in DIRECTIONS)]
