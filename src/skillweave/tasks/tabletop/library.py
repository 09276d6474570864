"""Skills of the tabletop pick-and-place: ``pick``, five carrying routes and ``place``.

A route carries the held object from the pick-up corner to the goal along a quadratic Bézier curve with its
own middle control point z (the path family of :mod:`skillweave.specify.bezier`): ``direct_route`` (straight,
the shortest), ``via_left`` / ``via_right`` (a moderate bend), ``careful_left`` / ``careful_right`` (a wide
bend towards a table corner, clear of the diagonal band where items lie, but long). Which of them a user
accepts depends on the scene and the user type; none of them knows the scene.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.skill import Skill
from skillweave.specify.bezier import bezier_path
from skillweave.tasks.tabletop.env import GOAL, GOAL_RADIUS, MAX_STEP, START

ROUTES: dict[str, tuple[float, float]] = {
    "direct_route": (0.5, 0.5), "via_left": (0.25, 0.75), "via_right": (0.75, 0.25),
    "careful_left": (0.0, 1.0), "careful_right": (1.0, 0.0),
}
PICK_RADIUS = 0.06  # routes start from within this of the pick-up corner
SPEED = 0.04  # route progress per step (table units along the curve, roughly)

_OBS = gym.spaces.Box(-0.5, 1.5, (6,), np.float64)
_ACT = gym.spaces.Box(-1.0, 1.0, (3,), np.float64)


def _toward(o: np.ndarray, target: np.ndarray, grip: float) -> np.ndarray:
    d = np.asarray(target, np.float64) - o[:2]
    n = float(np.linalg.norm(d))
    return np.array([*(d if n <= MAX_STEP else d * MAX_STEP / n), grip])


class Pick(Skill):
    """Move onto the object at the start corner and grasp it."""

    def __init__(self) -> None:
        super().__init__("pick", _OBS, _ACT)

    def observe(self, s: Any) -> np.ndarray:
        return np.asarray(s, np.float64)

    def can_start(self, s: Any) -> bool:
        o = np.asarray(s, np.float64)
        return o[2] < 0.5 and o[3] < 0.5 and np.linalg.norm(o[:2] - START) < 0.1

    def act(self, o: np.ndarray) -> np.ndarray:
        return _toward(o, START, 1.0 if np.linalg.norm(o[:2] - START) < 0.02 else 0.0)

    def termination(self, s: Any) -> float:
        return float(np.asarray(s)[2] > 0.5)


class Route(Skill):
    """Carry the held object along the Bézier curve start → z → goal; ends near the goal."""

    def __init__(self, name: str, z: tuple[float, float] | None = None, n_points: int = 60) -> None:
        super().__init__(name, _OBS, _ACT)
        self.z = np.asarray(ROUTES[name] if z is None else z, np.float64)
        self.curve = bezier_path(self.z, START, GOAL, n_points)
        seg = np.linalg.norm(np.diff(self.curve, axis=0), axis=1)
        self.arc = np.concatenate([[0.0], np.cumsum(seg)])
        self.s = 0.0

    def observe(self, s: Any) -> np.ndarray:
        return np.asarray(s, np.float64)

    def can_start(self, s: Any) -> bool:
        o = np.asarray(s, np.float64)
        return o[2] > 0.5 and o[3] < 0.5 and np.linalg.norm(o[:2] - START) < PICK_RADIUS

    def on_selected(self, s: Any, rng: np.random.Generator) -> None:
        super().on_selected(s, rng)
        self.s = 0.0

    def act(self, o: np.ndarray) -> np.ndarray:
        self.s = min(self.s + SPEED, float(self.arc[-1]))
        target = np.array([np.interp(self.s, self.arc, self.curve[:, i]) for i in range(2)])
        return _toward(o, target, 0.0)

    def termination(self, s: Any) -> float:
        o = np.asarray(s, np.float64)
        return float(self.s >= self.arc[-1] and np.linalg.norm(o[:2] - GOAL) < GOAL_RADIUS / 2)


class Place(Skill):
    """Release the object; applicable holding it near the goal."""

    def __init__(self) -> None:
        super().__init__("place", _OBS, _ACT)

    def observe(self, s: Any) -> np.ndarray:
        return np.asarray(s, np.float64)

    def can_start(self, s: Any) -> bool:
        o = np.asarray(s, np.float64)
        return o[2] > 0.5 and np.linalg.norm(o[:2] - GOAL) < GOAL_RADIUS

    def act(self, o: np.ndarray) -> np.ndarray:
        return np.array([0.0, 0.0, -1.0])

    def termination(self, s: Any) -> float:
        return float(np.asarray(s)[2] < 0.5)


def make_library() -> list[Skill]:
    """pick, the five routes (direct first: ties in Eq. 10 go to the first listed), place."""
    return [Pick(), *(Route(n) for n in ROUTES), Place()]
