"""Teleoperating the gear assembly (thesis §3.4.2) from the keyboard: Cartesian grip-site steps via IK.

The env takes absolute joint targets; a person thinks in the camera's frame. Keys move the grip site
target by ``step`` metres per control tick (the head camera looks along −x: image right is +y, image up is
−x), ``raise``/``lower`` move it in z, and the gripper is opened/closed explicitly. The target is kept
(not re-read from the lagging arm each tick, which would shrink every step to what the servos tracked)
and the library's IK (:meth:`GearKinematics.ik`, gripper pointing down) gives the joint targets; where IK
fails the target does not move and the arm holds. There is no LfII here: its node space for this task
is a VAE latent, not part of this page. Finished episodes, with the head camera images, go through the
crash-safe :class:`EpisodeRecorder` in ``<data>/gear_assembly`` (:class:`MujocoTeleopSession`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import ACTION, STATE, image_key

from .mujoco_teleop import MujocoTeleopSession
from .render import png_data_url

# key → grip-site displacement direction in the world frame (see the module docstring for the camera)
GEAR_KEYS = {"right": (0, 1, 0), "left": (0, -1, 0), "up": (-1, 0, 0), "down": (1, 0, 0),
             "raise": (0, 0, 1), "lower": (0, 0, -1)}
COMMAND = "cartesian_command"


class GearTeleopSession(MujocoTeleopSession):
    """One tab's gear teleoperation (see the module docstring); the store and frames are the base's."""

    name = "gear_assembly"

    def __init__(self, data_dir: Path, seed: int = 0, step: float = 0.005, image_size: int = 96,
                 max_steps: int = 1200):
        # imported here: MuJoCo + robosuite's scene assets cost seconds, paid only when someone picks this task
        from PIL import Image

        from skillweave.skills.motion_planning import PlanningFailure
        from skillweave.tasks.gear.env import TABLE_Z, GearAssemblyConfig, GearAssemblyEnv
        from skillweave.tasks.gear.kinematics import GearKinematics

        self._image = Image
        self._planning_failure = PlanningFailure
        # the reachable box above the table the target is kept in (m, world frame)
        self.box_low = np.array([-0.30, -0.35, TABLE_Z + 0.005])
        self.box_high = np.array([0.30, 0.35, TABLE_Z + 0.45])
        self.env = GearAssemblyEnv(GearAssemblyConfig(image_size=image_size, cameras=("head",), max_steps=max_steps))
        self.kin = GearKinematics()
        self.step_size = float(step)
        self.held: frozenset[str] = frozenset()
        self.lfii_on = False
        super().__init__(data_dir, seed)

    def _start_episode(self) -> None:
        self.gripper = -1.0  # -1 open, +1 closed (the env's convention)
        self.target = self.env.grip_pos()
        self.q_target = np.asarray(self.obs[STATE][:7], np.float64)
        self._pending_grip = False

    # --- messages ---------------------------------------------------------------------------------
    def set_keys(self, held: list[str], seq: int) -> None:
        self.held = frozenset(held)
        self.key_seq = seq

    def set_gripper(self, closed: bool, seq: int | None = None) -> None:
        g = 1.0 if closed else -1.0
        self._pending_grip = self._pending_grip or g != self.gripper
        self.gripper = g
        if seq is not None:
            self.key_seq = seq

    # --- the control loop ---------------------------------------------------------------------------
    def command(self) -> np.ndarray:
        """Cartesian step (3) + gripper (1) for the held keys."""
        v = np.sum([GEAR_KEYS[k] for k in self.held if k in GEAR_KEYS], axis=0) if self.held else np.zeros(3)
        n = float(np.linalg.norm(v))
        d = self.step_size * np.asarray(v, float) / n if n > 0 else np.zeros(3)
        return np.concatenate([d, [self.gripper]])

    def step(self) -> bool:
        """One control tick; the arm only moves while a key is held or the gripper command changed."""
        cmd = self.command()
        if self.done or (not np.any(cmd[:3]) and not self._pending_grip):
            return False
        self._pending_grip = False
        state_before = np.asarray(self.obs[STATE], np.float32)
        image_before = self.obs[image_key("head")]
        self.kin.sync(self.obs)
        if np.any(cmd[:3]):
            target = np.clip(self.target + cmd[:3], self.box_low, self.box_high)
            try:
                self.q_target = self.kin.ik(target, self.q_target)
                self.target = target
            except self._planning_failure:
                pass  # unreachable: keep the last reachable target, the arm holds
        action = np.concatenate([self.q_target, [self.gripper]])
        self.obs, _, terminated, truncated, self.info = self.env.step(action)
        self.recorder.add({STATE: state_before, image_key("head"): image_before,
                           ACTION: np.asarray(action, np.float32), COMMAND: cmd.astype(np.float32)})
        self.steps += 1
        if terminated or truncated:
            self.done = True
            self.success = bool(self.info.get("success", terminated))
        return True

    # --- the frame ----------------------------------------------------------------------------------
    def _frame_image(self) -> str:
        return png_data_url(self._image.fromarray(self.obs[image_key("head")]))

    def _frame_state(self) -> dict[str, Any]:
        grip = self.env.grip_pos()
        return {"x": float(grip[0]), "y": float(grip[1]), "z": float(grip[2]),
                "gripper": "closed" if self.gripper > 0 else "open",
                "gear_in_hand": bool(self.info.get("gear_in_hand", False)), "n_visited": None}

    def _frame_direction(self) -> list[float] | None:
        direction = self.command()[:3]
        return direction.tolist() if np.any(direction) else None
