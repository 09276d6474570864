"""Tabletop pick-and-place over the scenes of :mod:`skillweave.specify.scenes`.

An end effector moves on the unit table; an object waits at the table's start corner (0.08, 0.08) and must
be carried to the goal corner (0.92, 0.92) and released there. The kitchen items of the scene (cutlery,
plates, bowls, glasses) are not obstacles: every way across the table reaches the goal, but a user type's
specification (:mod:`skillweave.specify.demonstrators`) says which ways are acceptable.

Observation (= planning state), float64 (6,): ``[x, y, holding, placed, wx, wy]`` — the end effector, two
flags, and (wx, wy), the point of the carried object's path farthest from the start-goal chord (the start
until something is carried). That point summarises *how* the object went, so a goal-scorer term over end
states (:class:`~skillweave.scoring.SpecificationTerm` on columns 4-5) can judge the way start → w → goal.

Action, (3,): a displacement (clipped to length ``MAX_STEP``) and a gripper command (> 0.5 grasp within
``GRASP_RADIUS`` of the object, < −0.5 release). Releasing within ``GOAL_RADIUS`` of the goal ends the
episode with ``info["success"] = True``. ``carried`` holds the object's path from grasp to release (the
trajectory a user judges). Plain NumPy state: ``copy.deepcopy`` clones it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.specify.scenes import GOAL, START, Scene, random_scene, render

MAX_STEP = 0.06
GRASP_RADIUS = 0.03
GOAL_RADIUS = 0.05
NOISE = 0.002
MAX_STEPS = 200


def chord_offset(p: np.ndarray) -> np.ndarray:
    """Signed distance of points (..., 2) from the start-goal line (> 0 above it, towards (0, 1))."""
    u = (GOAL - START) / np.linalg.norm(GOAL - START)
    d = np.asarray(p, np.float64) - START
    return d[..., 1] * u[0] - d[..., 0] * u[1]


class TabletopEnv(gym.Env):
    """See the module docstring. The scene is drawn from the reset seed; ``options={"scene": Scene}`` fixes it."""

    observation_space = gym.spaces.Box(-0.5, 1.5, (6,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float64)

    def __init__(self, jitter: float = 0.03, noise: float = NOISE) -> None:
        self.jitter, self.noise = jitter, noise
        self.scene: Scene | None = None
        self.ee = START.copy()
        self.obj = START.copy()
        self.holding = self.placed = False
        self.far = START.copy()
        self.carried: list[np.ndarray] = []
        self.steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        scene = (options or {}).get("scene")
        self.scene = scene if scene is not None else random_scene(self.np_random)
        self.ee = START + self.np_random.uniform(-self.jitter, self.jitter, 2)
        self.obj = START.copy()
        self.holding = self.placed = False
        self.far = START.copy()
        self.carried = []
        self.steps = 0
        return self._obs(), {"success": False}

    def image(self) -> np.ndarray:
        """The scene seen from above, uint8 (100, 100, 3)."""
        assert self.scene is not None, "reset first"
        return render(self.scene)

    def _obs(self) -> np.ndarray:
        return np.array([*self.ee, float(self.holding), float(self.placed), *self.far])

    def step(self, action: Any):
        a = np.asarray(action, np.float64).reshape(3)
        d = a[:2]
        n = float(np.linalg.norm(d))
        if n > MAX_STEP:
            d = d * (MAX_STEP / n)
        self.ee = np.clip(self.ee + d + self.np_random.normal(0, self.noise, 2), 0.0, 1.0)
        self.steps += 1
        if not self.holding and a[2] > 0.5 and np.linalg.norm(self.ee - self.obj) < GRASP_RADIUS:
            self.holding = True
            self.carried = [self.obj.copy()]
        if self.holding:
            self.obj = self.ee.copy()
            self.carried.append(self.obj.copy())
            if abs(chord_offset(self.obj)) > abs(chord_offset(self.far)):
                self.far = self.obj.copy()
        success = False
        if self.holding and a[2] < -0.5:
            self.holding = False
            success = self.placed = bool(np.linalg.norm(self.obj - GOAL) < GOAL_RADIUS)
        truncated = self.steps >= MAX_STEPS and not success
        return self._obs(), float(success), success, truncated, {"success": success}

    def carried_path(self) -> np.ndarray:
        """The object's path from grasp to release, (T, 2) (empty (0, 2) before a grasp)."""
        return np.array(self.carried).reshape(-1, 2)


def apex_path(states: np.ndarray, n_points: int = 40) -> np.ndarray:
    """Decode planning states (..., 6) into the carried path their summary (wx, wy) stands for: the quadratic
    Bézier start → goal whose apex (t = 1/2) is w, i.e. control point z = 2w − (start + goal)/2; a state that
    carried nothing yet (w = start) decodes to the straight line. Returns (..., n_points, 2) table points —
    the ``table_xy`` of a :class:`~skillweave.specify.validity.PathValidity` judging end states by their way."""
    s = np.asarray(states, np.float64)
    w = s[..., 4:6]
    mid = 0.5 * (START + GOAL)
    nothing = np.all(np.abs(w - START) < 1e-9, axis=-1, keepdims=True)
    z = np.where(nothing, mid, 2.0 * w - mid)
    t = np.linspace(0.0, 1.0, n_points)[:, None]
    curve = (1 - t) ** 2 * START + t**2 * GOAL  # (P, 2)
    return curve + (2 * t * (1 - t)) * z[..., None, :]  # (..., P, 2)
