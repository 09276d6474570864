"""2-D navigation of thesis §5.4 (structured space): visit, in order, the four points where cos x = sin x.

Targets are x = π/4 + kπ (k = 0..3) on y = sin x, i.e. alternating y = ±√2/2. A target counts when the
agent comes within ``radius`` (0.2) of it *and* it is the next unvisited one. The agent starts at
(0, U(−π/2, π/2)) and acts with displacements (dx, dy).

Observation: ``[x, y, n_visited]`` (float64, shape (3,)). Location alone is ambiguous near a target
(arriving at target k and leaving it look alike), so the count of visited targets is part of the state,
as in the room-traversal task the thesis adapts.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.validation import InvalidInputError

N_TARGETS = 4


def default_targets() -> np.ndarray:
    """The four targets, array shape (4, 2): x = π/4 + kπ, y = sin x."""
    x = np.pi / 4 + np.pi * np.arange(N_TARGETS)
    return np.stack([x, np.sin(x)], axis=1)


@dataclass(frozen=True)
class NavigationTask:
    """Geometry of the task, shared by the env, the demonstrators and batched rollouts.

    Args:
        targets: array shape (n_targets, 2), visited in order.
        radius: a target counts within this distance (ε_range).
        start_x: x of the start.
        start_y_range: the start's y is uniform in this range.
        bounds: ((x_lo, x_hi), (y_lo, y_hi)) the agent is clipped into.
    """

    targets: np.ndarray = field(default_factory=default_targets)
    radius: float = 0.2
    start_x: float = 0.0
    start_y_range: tuple[float, float] = (-np.pi / 2, np.pi / 2)
    bounds: tuple[tuple[float, float], tuple[float, float]] = ((-1.0, 4 * np.pi + 1.0), (-np.pi, np.pi))

    @property
    def n_targets(self) -> int:
        return int(self.targets.shape[0])

    def sample_start(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Start locations, shape (2,) or (n, 2)."""
        m = 1 if n is None else n
        y = rng.uniform(*self.start_y_range, size=m)
        pos = np.stack([np.full(m, self.start_x), y], axis=1)
        return pos[0] if n is None else pos

    def region_x(self, k: int) -> tuple[float, float]:
        """x-range of region k: from the previous target (or the start) up to target k (Table 8)."""
        if not 0 <= k < self.n_targets:
            raise InvalidInputError(f"region must be in 0..{self.n_targets - 1}, got {k}")
        lo = self.start_x if k == 0 else float(self.targets[k - 1, 0])
        return lo, float(self.targets[k, 0])

    def clip(self, pos: np.ndarray) -> np.ndarray:
        """Clip positions (..., 2) into the workspace."""
        (xl, xh), (yl, yh) = self.bounds
        return np.stack([np.clip(pos[..., 0], xl, xh), np.clip(pos[..., 1], yl, yh)], axis=-1)

    def advance(self, pos: np.ndarray, n_visited: np.ndarray) -> np.ndarray:
        """Visited counts after reaching ``pos``: pos (B, 2), n_visited (B,) int -> (B,) int."""
        n_visited = np.asarray(n_visited)
        active = n_visited < self.n_targets
        nxt = self.targets[np.minimum(n_visited, self.n_targets - 1)]
        hit = active & (np.linalg.norm(pos - nxt, axis=-1) <= self.radius)
        return n_visited + hit.astype(n_visited.dtype)


class Navigation2DEnv(gym.Env):
    """Gymnasium env ``skillweave/Navigation2D-v0``.

    Reward 1 per newly visited target; terminated when all are visited (``info["success"]``); truncated
    after ``max_steps``. ``reset(options={"start": (x, y), "n_visited": k})`` starts anywhere (used to
    evaluate from region starts).
    """

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(self, task: NavigationTask | None = None, max_steps: int = 400, max_action: float = 0.5):
        self.task = task or NavigationTask()
        self.max_steps = int(max_steps)
        (xl, xh), (yl, yh) = self.task.bounds
        self.observation_space = gym.spaces.Box(
            low=np.array([xl, yl, 0.0]), high=np.array([xh, yh, float(self.task.n_targets)]), dtype=np.float64
        )
        self.action_space = gym.spaces.Box(-max_action, max_action, shape=(2,), dtype=np.float64)
        self._pos = np.zeros(2)
        self._n_visited = 0
        self._t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self._pos[0], self._pos[1], float(self._n_visited)], dtype=np.float64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        if "start" in options:
            start = np.asarray(options["start"], dtype=np.float64)
            if start.shape != (2,) or not np.all(np.isfinite(start)):
                raise InvalidInputError(f"options['start'] must be a finite (x, y), got {options['start']!r}")
            self._pos = self.task.clip(start)
        else:
            self._pos = self.task.sample_start(self.np_random)
        k = int(options.get("n_visited", 0))
        if not 0 <= k <= self.task.n_targets:
            raise InvalidInputError(f"options['n_visited'] must be in 0..{self.task.n_targets}, got {k}")
        self._n_visited = k
        self._t = 0
        return self._obs(), {"n_visited": k, "success": k == self.task.n_targets}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise InvalidInputError(f"action must be a finite (dx, dy), got {action!r}")
        a = np.clip(a, self.action_space.low, self.action_space.high)
        self._pos = self.task.clip(self._pos + a)
        before = self._n_visited
        self._n_visited = int(self.task.advance(self._pos[None], np.array([before]))[0])
        self._t += 1
        success = self._n_visited == self.task.n_targets
        truncated = (not success) and self._t >= self.max_steps
        reward = float(self._n_visited - before)
        return self._obs(), reward, success, truncated, {"n_visited": self._n_visited, "success": success}
