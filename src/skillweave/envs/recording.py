"""A Gymnasium wrapper that keeps every observation of the current episode (per-skill rollout data)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class FrameRecorder(gym.Wrapper):
    """Keeps every observation returned by ``reset``/``step`` in ``frames`` (cleared on ``reset``)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.frames: list[Any] = []

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.frames = [obs]
        return obs, info

    def step(self, action: Any):
        out = self.env.step(action)
        self.frames.append(out[0])
        return out
