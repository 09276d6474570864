"""A fast multi-stage pick-transport-insert task with image observations (NumPy rendering).

A gripper (blue square) must pick a block (red square), carry it across the workspace and insert it
into a slot (green outline). The slot is offset from its nominal place by a random amount that only
the image shows, so a skill that goes to the nominal slot rarely inserts the block; a closed-loop
image policy is needed for the last stage. Workspace [0, 1]², y up.

Observation (dict):
    ``observation.state``: float64 (5,): gripper x, y; block x, y; held flag.
    ``observation.images.top``: uint8 (S, S, 3) top-down view.
Action: float32 (3,) in [-1, 1]: gripper velocity (× ``max_speed`` per step) and grip command
(> 0.5 grasps when the gripper is within ``grasp_radius`` of the block, < −0.5 releases).
Success (terminated, ``info["success"]``): the block centre within ``tolerance`` (∞-norm) of the slot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

STATE_KEY = "observation.state"
IMAGE_KEY = "observation.images.top"
NOMINAL_SLOT = np.array([0.75, 0.45])


@dataclass(frozen=True)
class StageTaskConfig:
    """Task geometry and limits.

    Args:
        image_size: S, rendered image side (multiple of 8 for the VAE decoder).
        max_speed: gripper displacement per step at |action| = 1.
        slot_offset: the slot is NOMINAL_SLOT + U(−slot_offset, slot_offset)².
        tolerance: insertion tolerance (∞-norm).
        grasp_radius: grasp succeeds within this distance (∞-norm).
        max_steps: episode truncation.
    """

    image_size: int = 32
    max_speed: float = 0.04
    slot_offset: float = 0.1
    tolerance: float = 0.035
    grasp_radius: float = 0.04
    max_steps: int = 300


class StageTaskEnv(gym.Env):
    """Pick → transport → insert; see module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012  (Gymnasium convention)

    def __init__(self, config: StageTaskConfig | None = None, render_mode: str | None = "rgb_array", **kwargs: Any):
        self.config = config or StageTaskConfig(**kwargs)
        s = self.config.image_size
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Dict(
            {
                STATE_KEY: gym.spaces.Box(0.0, 1.0, (5,), np.float64),
                IMAGE_KEY: gym.spaces.Box(0, 255, (s, s, 3), np.uint8),
            }
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        # pixel centres in workspace units; row 0 is the top (y = 1)
        c = (np.arange(s) + 0.5) / s
        self._x, self._y = c[None, :], c[::-1][:, None]
        self.gripper = np.zeros(2)
        self.block = np.zeros(2)
        self.slot = NOMINAL_SLOT.copy()
        self.held = False
        self.steps = 0

    # -- state -----------------------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """The full simulator state (including the hidden slot position)."""
        return {
            "gripper": self.gripper.tolist(),
            "block": self.block.tolist(),
            "slot": self.slot.tolist(),
            "held": self.held,
            "steps": self.steps,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        r = self.np_random
        self.gripper = r.uniform(0.05, 0.35, 2)
        self.block = np.array([r.uniform(0.1, 0.4), r.uniform(0.6, 0.9)])
        self.slot = NOMINAL_SLOT + r.uniform(-self.config.slot_offset, self.config.slot_offset, 2)
        self.held, self.steps = False, 0
        state = (options or {}).get("state")
        if state is not None:  # restart from a recorded state (used to collect per-skill rollouts)
            self.gripper = np.asarray(state["gripper"], float).copy()
            self.block = np.asarray(state["block"], float).copy()
            self.slot = np.asarray(state["slot"], float).copy()
            self.held = bool(state["held"])
            self.steps = int(state.get("steps", 0))
        return self._obs(), {"success": False}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(3), -1.0, 1.0)
        cfg = self.config
        self.gripper = np.clip(self.gripper + a[:2] * cfg.max_speed, 0.0, 1.0)
        if a[2] > 0.5 and not self.held and np.abs(self.gripper - self.block).max() < cfg.grasp_radius:
            self.held = True
        elif a[2] < -0.5:
            self.held = False
        if self.held:
            self.block = self.gripper.copy()
        self.steps += 1
        success = bool(np.abs(self.block - self.slot).max() < cfg.tolerance)
        truncated = self.steps >= cfg.max_steps and not success
        return self._obs(), float(success), success, truncated, {"success": success}

    # -- rendering -------------------------------------------------------------------------------------
    def _box(self, centre: np.ndarray, half: float) -> np.ndarray:
        # anti-aliased coverage of an axis-aligned square, so sub-pixel positions stay visible
        px = 1.0 / self.config.image_size
        cx = np.clip((half - np.abs(self._x - centre[0])) / px + 0.5, 0.0, 1.0)
        cy = np.clip((half - np.abs(self._y - centre[1])) / px + 0.5, 0.0, 1.0)
        return cy * cx

    def render(self) -> np.ndarray:
        px = 1.0 / self.config.image_size
        img = np.full((self.config.image_size, self.config.image_size, 3), 0.92)
        ring = lambda c, h: np.clip(self._box(c, h) - self._box(c, h - 2 * px), 0, 1)  # noqa: E731
        # large, saturated shapes: the VAE latent must carry the gripper, block and slot positions
        layers = [
            (ring(self.slot, 0.1), (0.1, 0.7, 0.2)),
            (self._box(self.gripper, 0.08), (0.1, 0.2, 0.95)),
            (self._box(self.block, 0.05), (0.95, 0.15, 0.1)),
        ]
        for mask, colour in layers:
            img = img * (1 - mask[..., None]) + mask[..., None] * np.asarray(colour)
        return (img * 255 + 0.5).astype(np.uint8)

    def _obs(self) -> dict[str, np.ndarray]:
        state = np.array([*self.gripper, *self.block, float(self.held)])
        return {STATE_KEY: state, IMAGE_KEY: self.render()}
