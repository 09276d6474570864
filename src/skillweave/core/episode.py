"""Demonstrations as episodes of named, feature-typed frames (LeRobot-style keys).

Keys follow LeRobot's convention: ``observation.state``, ``observation.images.<camera>`` (uint8,
(T, H, W, 3)), ``action``; anything else is allowed. Every feature has the episode's length T on axis 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillweave.core.validation import InvalidInputError

STATE = "observation.state"
ACTION = "action"
IMAGE_PREFIX = "observation.images."
# Per-frame annotations that dataset formats carry: whether a person intervened (bool, (T,)) and which
# skill acted (integer codes (T,) into ``metadata[SKILL_NAMES]``; safetensors stores no strings).
INTERVENTION = "intervention"
SKILL = "skill"
SKILL_NAMES = "skill_names"


def image_key(camera: str) -> str:
    """The feature key of a camera's images."""
    return IMAGE_PREFIX + camera


@dataclass
class Episode:
    """One demonstration or rollout.

    Args:
        features: key -> array with shape (T, ...); every feature has the same T.
        metadata: JSON-able facts about the episode (task, seed, success, skill, ...).
    """

    features: dict[str, np.ndarray]
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.features = {k: np.asarray(v) for k, v in self.features.items()}
        self.validate()

    def __len__(self) -> int:
        return next(iter(self.features.values())).shape[0]

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self.features:
            raise KeyError(f"episode has no feature {key!r}; it has {sorted(self.features)}")
        return self.features[key]

    @property
    def cameras(self) -> list[str]:
        return sorted(k[len(IMAGE_PREFIX) :] for k in self.features if k.startswith(IMAGE_PREFIX))

    def validate(self) -> None:
        """Raise :class:`InvalidInputError` on empty, ragged, NaN or badly shaped features."""
        if not self.features:
            raise InvalidInputError("an episode needs at least one feature")
        lengths = {k: v.shape[0] if v.ndim else 0 for k, v in self.features.items()}
        if len(set(lengths.values())) != 1:
            raise InvalidInputError(f"episode features have different lengths: {lengths}")
        for k, v in self.features.items():
            if v.ndim == 0 or v.shape[0] == 0:
                raise InvalidInputError(f"feature {k!r} is empty")
            if v.dtype.kind == "f" and not np.isfinite(v).all():
                t = int(np.argwhere(~np.isfinite(v.reshape(v.shape[0], -1)))[0, 0])
                raise InvalidInputError(f"feature {k!r} has a NaN/inf at frame {t}")
            if k.startswith(IMAGE_PREFIX) and (v.ndim != 4 or v.shape[-1] not in (1, 3)):
                raise InvalidInputError(
                    f"image feature {k!r} must have shape (T, H, W, C) with C in (1, 3), got {v.shape}"
                )

    def progress(self) -> np.ndarray:
        """array, shape (T,): normalised time t/(T-1), the Goal Score label of each frame."""
        T = len(self)
        if T < 2:
            raise InvalidInputError("a demonstration needs at least 2 frames to define progress")
        return np.arange(T, dtype=np.float64) / (T - 1)


def check_episodes(episodes: Sequence[Episode], keys: Sequence[str] = ()) -> None:
    """Validate a demonstration set: non-empty, each has ``keys`` with matching per-frame shapes."""
    if len(episodes) == 0:
        raise InvalidInputError("the demonstration set is empty")
    ref: Mapping[str, tuple[int, ...]] = {}
    for i, ep in enumerate(episodes):
        if not isinstance(ep, Episode):
            raise InvalidInputError(f"demonstration {i} is a {type(ep).__name__}, expected Episode")
        for k in keys:
            if k not in ep.features:
                raise InvalidInputError(f"demonstration {i} lacks feature {k!r} (has {sorted(ep.features)})")
            shape = ep.features[k].shape[1:]
            if k in ref and ref[k] != shape:
                raise InvalidInputError(
                    f"demonstration {i}: feature {k!r} has per-frame shape {shape}, "
                    f"but demonstration 0 has {ref[k]}"
                )
            ref = {**ref, k: ref.get(k, shape)}
