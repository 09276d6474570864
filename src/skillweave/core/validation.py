"""Boundary checks with messages that say what to fix."""

from __future__ import annotations

from typing import Any

import numpy as np


class SkillSpaceError(ValueError):
    """A skill's observation or action does not match the space it declares."""


class InvalidInputError(ValueError):
    """Bad data at a library boundary (shapes, NaNs, empty sets, mismatched configs)."""


def check_finite(x: Any, what: str) -> np.ndarray:
    """Return ``x`` as a float array, raising :class:`InvalidInputError` if it holds NaN or inf."""
    arr = np.asarray(x, dtype=np.float64)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0].tolist()
        raise InvalidInputError(f"{what} contains {int(bad.sum())} non-finite value(s), first at index {idx}")
    return arr


def check_shape(x: np.ndarray, shape: tuple[int | None, ...], what: str) -> np.ndarray:
    """Check ``x.shape`` against ``shape`` where ``None`` matches any size."""
    if x.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, x.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise InvalidInputError(f"{what} must have shape {want}, got {tuple(x.shape)}")
    return x
