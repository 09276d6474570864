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
crash-safe :class:`EpisodeRecorder` in ``<data>/<task>``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import ACTION, STATE, image_key
from skillweave.core.validation import InvalidInputError
from skillweave.data.recorder import INDEX_FILE, EpisodeRecorder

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


class InspectionTeleopSession:
    """One tab's inspection teleoperation; same interface as :class:`~skillweave.app.teleop.TeleopSession`.

    Every call must come from one thread: the MuJoCo renderer's GL context lives in the thread that made it.
    """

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
        self.recorder = EpisodeRecorder(data_dir)
        index = Path(data_dir) / INDEX_FILE
        self.n_recorded = len(index.read_text().splitlines()) if index.is_file() else 0
        self.rng = np.random.default_rng(seed)
        self.key_seq = -1
        self.frame_seq = 0
        self._new_episode()

    def _new_episode(self, seed: int | None = None) -> None:
        self.seed = int(self.rng.integers(2**31)) if seed is None else int(seed)
        self.obs, self.info = self.env.reset(seed=self.seed)
        self.recorder.start({"task": self.name, "seed": self.seed, "strategy": "none", "demonstrator": "keyboard",
                             "moving": self.env.config.moving, "control_hz": self.env.config.control_hz})
        self.steps = 0
        self.done = False
        self.success = False
        self._since_step = self.ticks_per_step  # a new press moves at once
        self._pressed = False
        self._view: str | None = None

    # --- messages ---------------------------------------------------------------------------------
    def set_keys(self, held: list[str], seq: int) -> None:
        self.keys.held = frozenset(held)
        self.key_seq = seq
        self._pressed = self._pressed or self.keys.index() is not None  # a tap between two ticks counts

    def set_gripper(self, closed: bool, seq: int | None = None) -> None:
        raise InvalidInputError("the inspection task has no gripper (the camera only looks)")

    def set_lfii(self, on: bool) -> None:
        """Not offered for this task (see the module docstring)."""

    def reset(self, seed: int | None = None) -> None:
        self.recorder.discard()
        self._new_episode(seed)

    def finish(self) -> dict[str, Any]:
        info: dict[str, Any] = {"stored": False, "steps": self.steps}
        if self.steps:
            path = self.recorder.finish(success=self.success, length=self.steps,
                                        n_visited=int(self.obs["n_visited"][0]))
            self.n_recorded += 1
            info.update(stored=True, file=path.name, success=self.success, pushed=0)
        else:
            self.recorder.discard()
        self._new_episode()
        return info

    @property
    def n_demos(self) -> int:
        return self.n_recorded

    def close(self) -> None:
        self.recorder.discard()
        self.env.close()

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

    def frame(self) -> dict[str, Any]:
        self.frame_seq += 1
        cam = self.obs["eef_pos"]
        k = int(self.obs["n_visited"][0])
        idx = self.keys.index()
        return {
            "type": "frame",
            "task": self.name,
            "seq": self.frame_seq,
            "ack": self.key_seq,
            "image": self._render_view(),
            "state": {"x": float(cam[0]), "y": float(cam[1]), "z": float(cam[2]), "n_visited": k,
                      "next_part": self._part_names[k] if k < self._n_parts else None},
            "steps": self.steps,
            "pushing": False,
            "push": None,
            "alignment": None,
            "trigger_alignment": None,
            "threshold": 0.0,
            "strategy": "none",
            "lfii_on": False,
            "lfii_ready": False,
            "n_demos": self.n_recorded,
            "n_initial": 0,
            "interventions": 0,
            "done": self.done,
            "success": self.success,
            "direction": None if idx is None else self._key_directions[idx].tolist(),
        }
