"""The detour arena: [0, 10]², start near (1, 3), goal (9, 2).

A vertical wall at x ∈ [4.2, 4.4], y ∈ [0, 6.2] and a lip at y ∈ [6.0, 6.2], x ∈ [2.5, 4.4] form a pocket
x ∈ [2.5, 4.2], y < 6 that opens only to the west. Heading east from the start (what a goal score that grows
towards the goal rewards) ends in the pocket; the way round goes north first (a step that makes no progress
towards the goal), east above the wall, then south to the goal.

The observation is the position (x, y); an action is a displacement of length ≤ 0.5, applied in five
sub-steps that stop at the first one entering a wall or leaving the arena. The episode ends with
``info["success"] = True`` within 0.1 of the goal. Plain NumPy state, so ``copy.deepcopy`` clones it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

START = np.array([1.0, 3.0])
GOAL = np.array([9.0, 2.0])
SIZE = 10.0
# walls as (x0, x1, y0, y1)
WALLS = ((4.2, 4.4, 0.0, 6.2), (2.5, 4.4, 6.0, 6.2))
MAX_STEP = 0.5
GOAL_RADIUS = 0.1


def free(p: np.ndarray) -> bool:
    """True where a position is inside the arena and outside every wall."""
    x, y = float(p[0]), float(p[1])
    if not (0.0 <= x <= SIZE and 0.0 <= y <= SIZE):
        return False
    return not any(x0 <= x <= x1 and y0 <= y <= y1 for x0, x1, y0, y1 in WALLS)


def move(p: np.ndarray, a: np.ndarray, substeps: int = 5) -> np.ndarray:
    """Where a displacement ``a`` from ``p`` ends, stopped at the first sub-step that would be blocked."""
    p = np.asarray(p, np.float64).copy()
    for _ in range(substeps):
        q = p + a / substeps
        if not free(q):
            break
        p = q
    return p


class DetourEnv(gym.Env):
    """See the module docstring. ``options={"start": (x, y)}`` starts elsewhere (tests)."""

    observation_space = gym.spaces.Box(0.0, SIZE, (2,), np.float64)
    action_space = gym.spaces.Box(-MAX_STEP, MAX_STEP, (2,), np.float64)

    def __init__(self, jitter: float = 0.3) -> None:
        self.jitter = jitter
        self.pos = START.copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options and "start" in options:
            self.pos = np.asarray(options["start"], np.float64).copy()
        else:
            self.pos = START + self.np_random.uniform(-self.jitter, self.jitter, 2)
        return self.pos.copy(), {"success": False}

    def step(self, action: Any):
        a = np.asarray(action, np.float64).reshape(2)
        n = float(np.linalg.norm(a))
        if n > MAX_STEP:
            a = a * (MAX_STEP / n)
        self.pos = move(self.pos, a)
        done = bool(np.linalg.norm(self.pos - GOAL) < GOAL_RADIUS)
        return self.pos.copy(), float(done), done, False, {"success": done}
