"""Teleoperating the inspection task (thesis §5.4) from the keyboard: the person takes the scripted expert's place.

The browser's held keys feed :class:`~skillweave.tasks.inspection.KeyboardInspection` through
:class:`HeldInspectionKeys` (an ``InspectionKeyInput``), the same demonstrator contract the simulated expert
fills, so a recorded demonstration has the expert's action space: 2 cm end-effector displacements at the
env's 10 Hz. Arrows move the camera in the wrist image's plane (two arrows: a diagonal), Q/E (PageUp/PageDown)
raise/lower it; while a vertical key is held it wins over the arrows. The app ticks faster than the env, so
the env steps every ``app_hz / control_hz`` ticks while a key is held, the first tick of a press at once (with
moving parts it keeps stepping after the first press: see :meth:`InspectionTeleopSession.step`).

The page shows the wrist camera (what the robot's learner sees, drawn larger than the 64 px it records) beside
a top-down overview of the table (oriented like the wrist image: the robot at the bottom) and names the next
part to inspect. There is no LfII here: its node space for this task is a VAE latent, built offline by the
experiment. Finished episodes (64 px wrist images, camera position, parts, actions, key indices) go through the
crash-safe :class:`EpisodeRecorder` in ``<data>/<task>`` (:class:`MujocoTeleopSession`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import ACTION, STATE, image_key
from skillweave.core.validation import InvalidInputError

from .mujoco_teleop import MujocoTeleopSession
from .render import png_data_url
from .teleop import TASKS, HeldKeys

INSPECTION_TASKS = tuple(t for t in TASKS if t.startswith("inspection"))  # static and moving parts
KEY = "key"  # feature: the index into KEY_DIRECTIONS pressed at each step (-1: none, moving parts only)
PARTS = "parts"  # feature: (4, 3) the parts' positions at each step (moving parts move)


class HeldInspectionKeys(HeldKeys):
    """The browser's held keys as an ``InspectionKeyInput``: arrows → image directions 0..7, lower 8, raise 9."""

    def index(self) -> int | None:
        """The key index of the held combination; None when nothing (or only opposites) is held."""
        vertical = ("lower" in self.held) != ("raise" in self.held)
        if vertical:
            return 8 if "lower" in self.held else 9
        return self.direction()

    def key(self, obs: Any, rng: np.random.Generator) -> int:
        k = self.index()
        if k is None:
            raise InvalidInputError("no direction key is held")
        return k


class InspectionTeleopSession(MujocoTeleopSession):
    """One tab's inspection teleoperation (see the module docstring); the store and frames are the base's."""

    def __init__(self, data_dir: Path, task: str = "inspection", seed: int = 0, app_hz: float = 20.0,
                 view_px: int = 160):
        if task not in INSPECTION_TASKS:
            raise InvalidInputError(f"unknown inspection task {task!r}; choose from {', '.join(INSPECTION_TASKS)}")
        # imported here: MuJoCo + robosuite's scene assets cost seconds, paid only when someone picks this task
        from PIL import Image

        from skillweave.tasks.inspection import (
            KEY_DIRECTIONS,
            N_PARTS,
            PART_NAMES,
            InspectionConfig,
            InspectionEnv,
            KeyboardInspection,
        )
        from skillweave.tasks.inspection.env import OVERVIEW

        self._image = Image
        self._overview = OVERVIEW
        self._key_directions = KEY_DIRECTIONS
        self._part_names = PART_NAMES
        self._n_parts = N_PARTS
        self.name = task
        self.env = InspectionEnv(InspectionConfig(moving=task == "inspection_moving"))
        self.keys = HeldInspectionKeys()
        self.person = KeyboardInspection(self.keys, step=self.env.config.max_step)
        self.ticks_per_step = max(1, round(app_hz / self.env.config.control_hz))
        self.view_px = int(view_px)
        super().__init__(data_dir, seed)

    def _start_episode(self) -> None:
        self._since_step = self.ticks_per_step  # a new press moves at once
        self._pressed = False
        self._view: str | None = None

    def _episode_metadata(self) -> dict[str, Any]:
        return {"demonstrator": "keyboard", "moving": self.env.config.moving, "control_hz": self.env.config.control_hz}

    def _finish_metadata(self) -> dict[str, Any]:
        return {"n_visited": int(self.obs["n_visited"][0])}

    # --- messages ---------------------------------------------------------------------------------
    def set_keys(self, held: list[str], seq: int) -> None:
        self.keys.held = frozenset(held)
        self.key_seq = seq
        self._pressed = self._pressed or self.keys.index() is not None  # a tap between two ticks counts

    def set_gripper(self, closed: bool, seq: int | None = None) -> None:
        raise InvalidInputError("the inspection task has no gripper (the camera only looks)")

    # --- the control loop ---------------------------------------------------------------------------
    def step(self) -> bool:
        """One app tick; the env steps (and records) at its control rate while a key is held. With moving parts
        the world does not wait for the person: after the episode's first press it steps every control period,
        with a zero displacement (key -1) while no key is held."""
        self._since_step += 1
        idx = self.keys.index()
        keeps_moving = self.env.config.moving and self._pressed
        if self.done or (idx is None and not keeps_moving) or self._since_step < self.ticks_per_step:
            return False
        self._since_step = 0
        if idx is None:
            key, action = -1, np.zeros(3)
        else:
            key, action = self.keys.key(self.obs, self.rng), self.person.act(self.obs, self.rng)
        before = self.obs
        self.obs, _, terminated, truncated, self.info = self.env.step(action)
        self.recorder.add({
            STATE: np.concatenate([before["eef_pos"], before["n_visited"]]).astype(np.float32),
            image_key("wrist"): before["image"],
            PARTS: before["parts"].astype(np.float32),
            ACTION: action.astype(np.float32),
            KEY: np.int32(key),
        })
        self.steps += 1
        self._view = None
        if terminated or truncated:
            self.done = True
            self.success = bool(self.info["success"])
        return True

    def _render_view(self) -> str:
        """The wrist camera beside the overview, as a PNG data URL (re-rendered only after an env step)."""
        if self._view is None:
            n = self.view_px
            wrist = self.env.render_camera(n)
            front = self.env.render_camera(n, camera=self._overview)
            self._view = png_data_url(self._image.fromarray(np.concatenate([wrist, front], axis=1)))
        return self._view

    # --- the frame ----------------------------------------------------------------------------------
    def _frame_image(self) -> str:
        return self._render_view()

    def _frame_state(self) -> dict[str, Any]:
        cam = self.obs["eef_pos"]
        k = int(self.obs["n_visited"][0])
        return {"x": float(cam[0]), "y": float(cam[1]), "z": float(cam[2]), "n_visited": k,
                "next_part": self._part_names[k] if k < self._n_parts else None}

    def _frame_direction(self) -> list[float] | None:
        idx = self.keys.index()
        return None if idx is None else self._key_directions[idx].tolist()
