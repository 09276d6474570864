"""What the MuJoCo teleoperation pages share: the episode store, the episode life cycle and the frame message.

The gear assembly (:mod:`.gear_teleop`) and inspection (:mod:`.inspection_teleop`) sessions differ in how a
tick turns held keys into an env action and in what their frame shows; recording finished episodes through
the crash-safe :class:`EpisodeRecorder` in ``<data>/<task>``, counting what the folder already holds, seeding
the episodes and the parts of the frame message that belong to LfII (not offered on these pages: their node
space is a VAE latent) are the same, and live here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skillweave.data.recorder import INDEX_FILE, EpisodeRecorder

from .teleop import frame_message


class MujocoTeleopSession:
    """Base of one tab's MuJoCo teleoperation; same interface as :class:`~skillweave.app.teleop.TeleopSession`.

    A subclass builds its env (``self.env``, with ``reset(seed)``/``step``/``close``) and whatever its ticks
    need, then calls ``super().__init__``, which starts the first episode. It implements :meth:`step`,
    :meth:`set_keys`, :meth:`set_gripper`, :meth:`_frame_image`, :meth:`_frame_state` and
    :meth:`_frame_direction`, and may extend :meth:`_episode_metadata`, :meth:`_finish_metadata` and
    :meth:`_start_episode`. Every call must come from one thread: the MuJoCo renderer's GL context lives in
    the thread that made it.
    """

    name: str
    env: Any

    def __init__(self, data_dir: Path, seed: int = 0):
        self.recorder = EpisodeRecorder(data_dir)
        index = Path(data_dir) / INDEX_FILE
        self.n_recorded = len(index.read_text().splitlines()) if index.is_file() else 0
        self.rng = np.random.default_rng(seed)
        self.key_seq = -1  # last key message applied (frames echo it so the page can time key → frame)
        self.frame_seq = 0
        self._new_episode()

    def _new_episode(self, seed: int | None = None) -> None:
        self.seed = int(self.rng.integers(2**31)) if seed is None else int(seed)
        self.obs, self.info = self.env.reset(seed=self.seed)
        self.steps = 0
        self.done = False
        self.success = False
        self._start_episode()
        self.recorder.start({"task": self.name, "seed": self.seed, "strategy": "none", **self._episode_metadata()})

    def _start_episode(self) -> None:
        """Per-episode state of the subclass, set after the env's reset (``self.obs`` is the first observation)."""

    def _episode_metadata(self) -> dict[str, Any]:
        """Extra metadata stored with each episode (beside task, seed and strategy)."""
        return {}

    def _finish_metadata(self) -> dict[str, Any]:
        """Extra metadata stored when an episode ends (beside success and length)."""
        return {}

    # --- messages ---------------------------------------------------------------------------------
    def set_lfii(self, on: bool) -> None:
        """Not offered on the MuJoCo pages (see the module docstring)."""

    def reset(self, seed: int | None = None) -> None:
        """Discard the running episode and start a new one."""
        self.recorder.discard()
        self._new_episode(seed)

    def finish(self) -> dict[str, Any]:
        """Store the running episode (if it has steps) and start a new one."""
        info: dict[str, Any] = {"stored": False, "steps": self.steps}
        if self.steps:
            path = self.recorder.finish(success=self.success, length=self.steps, **self._finish_metadata())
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

    # --- the frame ----------------------------------------------------------------------------------
    def _frame_image(self) -> str:
        """The page's image as a data URL."""
        raise NotImplementedError

    def _frame_state(self) -> dict[str, Any]:
        """The state panel's fields."""
        raise NotImplementedError

    def _frame_direction(self) -> list[float] | None:
        """The commanded direction (world frame, 3) drawn on the page; None while no key moves the robot."""
        raise NotImplementedError

    def frame(self) -> dict[str, Any]:
        """The frame message for the current state."""
        self.frame_seq += 1
        return frame_message(task=self.name, seq=self.frame_seq, ack=self.key_seq, image=self._frame_image(),
                             state=self._frame_state(), steps=self.steps, n_demos=self.n_recorded,
                             done=self.done, success=self.success, direction=self._frame_direction())
