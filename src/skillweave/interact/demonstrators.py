"""Demonstrators Π for the 2-D navigation task (§5.4): a noisy expert and an 8-direction keyboard.

Both read the state ``[x, y, n_visited]`` and head for the next unvisited target from wherever they are,
so after an intervention pushes them away they recover as a real demonstrator would.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from skillweave.core.validation import InvalidInputError

EIGHT_DIRECTIONS = np.array([[np.cos(a), np.sin(a)] for a in np.arange(8) * np.pi / 4])  # E, NE, N, NW, W, SW, S, SE


class Demonstrator(Protocol):
    """Anything that proposes the demonstrator's action Π(o) for an observation."""

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Action (d_a,) for observation (d_obs,)."""
        ...


def _heading(obs: np.ndarray, targets: np.ndarray) -> float:
    k = round(float(obs[2]))
    if k >= targets.shape[0]:
        raise InvalidInputError("every target is visited: the demonstration is over")
    delta = targets[k] - obs[:2]
    return float(np.arctan2(delta[1], delta[0]))


class ExpertDemonstrator:
    """Heads for the next unvisited target with step ``step`` and N(0, noise²) heading noise (radians)."""

    def __init__(self, targets: np.ndarray, step: float = 0.1, noise: float = 0.1):
        self.targets = np.asarray(targets, dtype=np.float64)
        self.step = float(step)
        self.noise = float(noise)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a = _heading(obs, self.targets) + rng.normal(0.0, self.noise)
        return self.step * np.array([np.cos(a), np.sin(a)])


class KeyInput(Protocol):
    """Source of key presses: index 0..7 into :data:`EIGHT_DIRECTIONS` (a real keyboard plugs in here)."""

    def key(self, obs: np.ndarray, rng: np.random.Generator) -> int: ...


class SimulatedKeys:
    """Presses the arrow combination closest to the heading of the next target."""

    def __init__(self, targets: np.ndarray):
        self.targets = np.asarray(targets, dtype=np.float64)

    def key(self, obs: np.ndarray, rng: np.random.Generator) -> int:
        return round(_heading(obs, self.targets) / (np.pi / 4)) % 8


class KeyboardDemonstrator:
    """8-direction keyboard demonstrator: each key press moves ``step`` along one of 8 directions."""

    def __init__(self, keys: KeyInput, step: float = 0.1):
        self.keys = keys
        self.step = float(step)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        k = self.keys.key(obs, rng)
        if not 0 <= k < 8:
            raise InvalidInputError(f"key index must be in 0..7, got {k}")
        return self.step * EIGHT_DIRECTIONS[k]
