"""Episode-level wrappers of the inspection env: one fixed assembly, a hold over the last part, filming.

:class:`FixedAssembly` keeps one layout for every reset (the thesis's task is one assembly; a layout redrawn at
every reset could not be found from a camera that does not see it yet). :class:`HoldAtLastPart` lets the
episode run ``steps`` more steps after the last part is inspected, so the demonstrator finishes its inspection
and holds over the part: without it the episode ends the step the purple small gear is inspected and the
frames hold it once or twice, while the other parts are seen on the way in and out (docs/inspection-task.md).
:class:`FilmEpisodes` renders the wrist and overview cameras at every step of one chosen episode, for videos.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.tasks.inspection.env import CAMERA, OVERVIEW


class FixedAssembly(gym.Wrapper):
    """Every reset uses the parts' centres ``layout`` (4, 2) (m); everything else is drawn from the seed."""

    def __init__(self, env: gym.Env, layout: np.ndarray):
        super().__init__(env)
        self.layout = np.asarray(layout, dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        return self.env.reset(seed=seed, options={**(options or {}), "parts_xy": self.layout})


class HoldAtLastPart(gym.Wrapper):
    """Terminate ``steps`` steps after the env first reports success (all parts inspected), not at once.

    During the hold the reward is 0 and ``info["success"]`` already True; the final step carries the env's
    reward. Truncation passes through (the inner env never truncates after success). ``snapshot`` /
    ``restore`` include the hold's progress.
    """

    def __init__(self, env: gym.Env, steps: int):
        super().__init__(env)
        if steps < 0:
            raise InvalidInputError(f"HoldAtLastPart.steps must be >= 0, got {steps}")
        self.steps = int(steps)
        self.held = -1  # steps since success; -1 before it

    def reset(self, **kwargs: Any) -> Any:
        self.held = -1
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated:
            self.held += 1
            if self.held < self.steps:
                return obs, 0.0, False, truncated, info
        return obs, reward, terminated, truncated, info

    def snapshot(self) -> dict[str, np.ndarray]:
        return {**self.env.unwrapped.snapshot(), "held": np.array([self.held])}

    def restore(self, snap: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        self.held = int(snap["held"][0])
        return self.env.unwrapped.restore({k: v for k, v in snap.items() if k != "held"})


class FilmEpisodes(gym.Wrapper):
    """Films one episode, the ``episode``-th reset from 0 (None: none): ``frames`` (T + 1, size, 2·size, 3)
    uint8, the wrist camera (left) beside the top-down overview with the arm (right), from its reset on."""

    def __init__(self, env: gym.Env, episode: int | None = None, size: int = 128):
        super().__init__(env)
        self.episode, self.size = episode, int(size)
        self.n_resets = 0
        self._frames: list[np.ndarray] = []

    @property
    def frames(self) -> np.ndarray:
        return np.stack(self._frames) if self._frames else np.zeros((0, self.size, 2 * self.size, 3), np.uint8)

    def _film(self) -> None:
        if self.episode is not None and self.n_resets == self.episode + 1:
            base = self.env.unwrapped
            self._frames.append(np.concatenate([base.render_camera(self.size, CAMERA),
                                                base.render_camera(self.size, OVERVIEW, with_robot=True)], axis=1))

    def reset(self, **kwargs: Any) -> Any:
        out = self.env.reset(**kwargs)
        self.n_resets += 1
        self._film()
        return out

    def step(self, action: np.ndarray) -> Any:
        out = self.env.step(action)
        self._film()
        return out


__all__ = ["FilmEpisodes", "FixedAssembly", "HoldAtLastPart"]
