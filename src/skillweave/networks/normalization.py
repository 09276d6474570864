"""Input normalisation for images and vectors, stored beside the weights as JSON."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from skillweave.core.validation import InvalidInputError


@dataclass
class FeatureNormalizer:
    """Standardises one feature: images per channel (scaled to [0, 1] first), vectors per dimension.

    Args:
        frame_shape: per-frame shape as stored, (H, W, C) for images or (D,) for vectors.
        mean / std: per-channel (images) or per-dimension (vectors) statistics.
    """

    frame_shape: tuple[int, ...]
    mean: np.ndarray
    std: np.ndarray

    @property
    def is_image(self) -> bool:
        return len(self.frame_shape) == 3

    @property
    def in_shape(self) -> tuple[int, ...]:
        """Network input shape: (C, H, W) for images, (D,) for vectors."""
        if self.is_image:
            h, w, c = self.frame_shape
            return (c, h, w)
        return (int(np.prod(self.frame_shape)),)

    @classmethod
    def fit(cls, x: np.ndarray, what: str = "feature") -> FeatureNormalizer:
        """Statistics of ``x``, shape (N, H, W, C) images or (N, D) vectors."""
        x = np.asarray(x)
        if x.ndim not in (2, 4):
            raise InvalidInputError(f"{what}: expected (N, D) vectors or (N, H, W, C) images, got {x.shape}")
        if x.ndim == 4:
            f = _image_float(x)
            mean, std = f.mean(axis=(0, 1, 2)), f.std(axis=(0, 1, 2))
        else:
            f = x.astype(np.float64)
            mean, std = f.mean(0), f.std(0)
        return cls(
            tuple(int(s) for s in x.shape[1:]), mean.astype(np.float32), np.maximum(std, 1e-3).astype(np.float32)
        )

    def check(self, x: np.ndarray, what: str) -> np.ndarray:
        """Check per-frame shape and finiteness; returns ``x`` as an array with a batch axis."""
        x = np.asarray(x)
        if x.shape[1:] != self.frame_shape:
            if x.shape == self.frame_shape:
                raise InvalidInputError(
                    f"{what}: got one frame of shape {x.shape}; pass a batch (N, *{self.frame_shape})"
                )
            raise InvalidInputError(
                f"{what}: per-frame shape {x.shape[1:]} does not match the trained shape {self.frame_shape}"
                + (" (different image size or number of channels)" if self.is_image else "")
            )
        if x.dtype.kind == "f" and not np.isfinite(x).all():
            bad = int(np.argwhere(~np.isfinite(x.reshape(x.shape[0], -1)))[0, 0])
            raise InvalidInputError(f"{what}: frame {bad} contains NaN/inf")
        return x

    def transform(self, x: np.ndarray) -> torch.Tensor:
        """Normalised float32 tensor, (N, C, H, W) for images or (N, D) for vectors."""
        if self.is_image:
            f = (_image_float(x) - self.mean) / self.std
            return torch.from_numpy(np.ascontiguousarray(f.transpose(0, 3, 1, 2), dtype=np.float32))
        f = (np.asarray(x, dtype=np.float32).reshape(len(x), -1) - self.mean) / self.std
        return torch.from_numpy(np.ascontiguousarray(f, dtype=np.float32))

    def to_dict(self) -> dict[str, Any]:
        return {"frame_shape": list(self.frame_shape), "mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: Any, where: str = "normalisation stats") -> FeatureNormalizer:
        """Stats written by :meth:`to_dict`, validated: ``where`` (file and entry) names the culprit.

        ``frame_shape`` must be positive integers; ``mean``/``std`` one finite value per channel (images)
        or per dimension (vectors), ``std > 0``. Anything else would broadcast or divide by zero into
        shifted or NaN outputs, so it is an :class:`InvalidInputError`.
        """
        if not isinstance(d, dict) or not {"frame_shape", "mean", "std"} <= set(d):
            got = sorted(d) if isinstance(d, dict) else type(d).__name__
            raise InvalidInputError(f"{where}: expected an object with frame_shape, mean, std; got {got}")
        shape = d["frame_shape"]
        if (not isinstance(shape, list) or len(shape) not in (1, 3)
                or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in shape)):
            raise InvalidInputError(f"{where}: frame_shape must be [D] or [H, W, C] positive integers, got {shape!r}")
        n = shape[-1] if len(shape) == 3 else shape[0]
        stats = {}
        for key in ("mean", "std"):
            try:
                v = np.asarray(d[key], dtype=np.float64)
            except (TypeError, ValueError):
                raise InvalidInputError(f"{where}: {key} must be a list of numbers, got {d[key]!r}") from None
            if v.shape != (n,):
                raise InvalidInputError(
                    f"{where}: {key} has shape {v.shape}, frame_shape {shape} needs ({n},) (one per "
                    + ("channel)" if len(shape) == 3 else "dimension)")
                )
            if not np.isfinite(v).all():
                raise InvalidInputError(f"{where}: {key} holds NaN/inf")
            stats[key] = v.astype(np.float32)
        if (stats["std"] <= 0).any():
            raise InvalidInputError(f"{where}: std must be > 0, got {stats['std'].min()} at index "
                                    f"{int(np.argmin(stats['std']))}")
        return cls(tuple(shape), stats["mean"], stats["std"])


def _image_float(x: np.ndarray) -> np.ndarray:
    # uint8 images are scaled to [0, 1]; float images are taken as already in [0, 1].
    return x.astype(np.float32) / 255.0 if x.dtype == np.uint8 else x.astype(np.float32)


def images_to_unit(x: np.ndarray) -> torch.Tensor:
    """uint8/float images (N, H, W, C) → float tensor (N, C, H, W) in [0, 1] (reconstruction targets)."""
    return torch.from_numpy(np.ascontiguousarray(_image_float(np.asarray(x)).transpose(0, 3, 1, 2)))


def unit_to_images(x: torch.Tensor) -> np.ndarray:
    """float tensor (N, C, H, W) in [0, 1] → uint8 images (N, H, W, C)."""
    return (x.detach().clamp(0, 1).permute(0, 2, 3, 1).numpy() * 255 + 0.5).astype(np.uint8)
