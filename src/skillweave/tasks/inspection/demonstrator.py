"""Demonstrators for the inspection task: the thesis's noisy expert and a keyboard for a teleoperating person.

Both follow the ``Demonstrator`` protocol of :mod:`skillweave.interact.demonstrators` (``act(obs, rng) ->
action (3,)``), reading the env's observation dict, and head for the next uninspected part from wherever the
camera is, so after an intervention pushes them away they recover as a real demonstrator would.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.tasks.inspection.env import N_PARTS, InspectionConfig

_DEFAULTS = InspectionConfig()

# Key index -> unit world displacement. 0-7 are the eight directions of the wrist image (0 image-right, then
# counter-clockwise in 45° steps: 2 is image-up); the image's up is world +x and its right world -y (see
# ``env.inspection_xml``). 8 lowers the camera towards the table, 9 raises it.
_IMAGE_RIGHT, _IMAGE_UP = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
KEY_DIRECTIONS = np.array(
    [np.cos(a) * _IMAGE_RIGHT + np.sin(a) * _IMAGE_UP for a in np.arange(8) * np.pi / 4]
    + [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]
)
KEY_NAMES = ("right", "up-right", "up", "up-left", "left", "down-left", "down", "down-right", "lower", "raise")
N_KEYS = len(KEY_NAMES)


def next_inspection_point(obs: dict[str, np.ndarray], height: float) -> np.ndarray:
    """array (3,): the point above the next uninspected part that the camera must reach; once every part is
    inspected, the last part's (a demonstrator holds over it while the episode lasts, ``HoldAtLastPart``)."""
    k = min(round(float(np.asarray(obs["n_visited"]).reshape(-1)[0])), N_PARTS - 1)
    return np.asarray(obs["parts"], dtype=np.float64)[k] + np.array([0.0, 0.0, height])


class InspectionExpert:
    """Heads for the next uninspected part's inspection point with step ``step`` (m) and Gaussian direction noise.

    The 2-D expert's heading noise N(0, noise²) (radians) becomes, in 3-D, an isotropic N(0, noise² I) added to
    the unit direction before renormalising: each perpendicular component of the heading error then has standard
    deviation ≈ ``noise`` radians. Near the point the step shrinks to the remaining distance.
    """

    def __init__(self, step: float = _DEFAULTS.max_step, noise: float = 0.1,
                 height: float = _DEFAULTS.inspect_height):
        if step <= 0 or noise < 0:
            raise InvalidInputError(f"InspectionExpert needs step > 0 and noise >= 0, got {step}, {noise}")
        self.step = float(step)
        self.noise = float(noise)
        self.height = float(height)

    def act(self, obs: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        delta = next_inspection_point(obs, self.height) - np.asarray(obs["eef_pos"], dtype=np.float64)
        dist = float(np.linalg.norm(delta))
        if dist < 1e-9:
            return np.zeros(3)
        u = delta / dist + rng.normal(0.0, self.noise, 3)
        u /= np.linalg.norm(u)
        return min(self.step, dist) * u


class InspectionKeyInput(Protocol):
    """Source of key presses: an index into :data:`KEY_DIRECTIONS` (the browser's keyboard plugs in here).

    The inspection task's counterpart of :class:`skillweave.interact.demonstrators.KeyInput`, with ten keys
    (eight image-plane directions, lower, raise) and the env's observation dict.
    """

    def key(self, obs: dict[str, np.ndarray], rng: np.random.Generator) -> int: ...


class SimulatedInspectionKeys:
    """Presses the key closest to the way to the next inspection point: lower/raise while the height error is
    larger than the horizontal one, else the nearest of the eight image directions."""

    def __init__(self, height: float = _DEFAULTS.inspect_height):
        self.height = float(height)

    def key(self, obs: dict[str, np.ndarray], rng: np.random.Generator) -> int:
        delta = next_inspection_point(obs, self.height) - np.asarray(obs["eef_pos"], dtype=np.float64)
        if abs(delta[2]) > np.linalg.norm(delta[:2]):
            return 8 if delta[2] < 0 else 9
        return int(np.argmax(KEY_DIRECTIONS[:8, :2] @ delta[:2]))


class KeyboardInspection:
    """Keyboard demonstrator: each key press moves the camera ``step`` (m) along :data:`KEY_DIRECTIONS`."""

    def __init__(self, keys: InspectionKeyInput, step: float = _DEFAULTS.max_step):
        self.keys = keys
        self.step = float(step)

    def act(self, obs: dict[str, np.ndarray], rng: np.random.Generator) -> np.ndarray:
        return key_action(self.keys.key(obs, rng), self.step)


def key_action(key: int, step: float = _DEFAULTS.max_step) -> np.ndarray:
    """array (3,): the displacement of one press of key ``key`` (0..9)."""
    if not 0 <= key < N_KEYS:
        raise InvalidInputError(f"key index must be in 0..{N_KEYS - 1}, got {key}")
    return step * KEY_DIRECTIONS[key]
