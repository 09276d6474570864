"""Planning state of the detour task: the robot's position (x, y)."""

from __future__ import annotations

from typing import Any

import numpy as np


class DetourEncoder:
    """Observation → planning state [x, y] (float64)."""

    dim = 2

    def encode(self, observation: Any) -> np.ndarray:
        return np.asarray(observation, np.float64).reshape(-1)[:2].copy()
