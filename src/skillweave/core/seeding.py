"""Seeding: one integer seed spawns independent, reproducible streams for every component."""

from __future__ import annotations

import random

import numpy as np


def seed_everything(seed: int) -> np.random.Generator:
    """Seed Python, NumPy and torch (if imported) and return a NumPy generator for ``seed``."""
    random.seed(seed)
    np.random.seed(seed % (2**32))  # noqa: NPY002  (third-party code may still use the legacy global RNG)
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # torch is a dependency, but core must not require it
        pass
    return np.random.default_rng(seed)


def spawn(rng: np.random.Generator, n: int) -> list[np.random.Generator]:
    """n independent child generators of ``rng``."""
    return [np.random.default_rng(s) for s in rng.bit_generator.seed_seq.spawn(n)]  # type: ignore[attr-defined]
