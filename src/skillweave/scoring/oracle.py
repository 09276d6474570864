"""Oracle goal scorers for tasks whose progress is known (the random walk), with optional noise."""

from __future__ import annotations

import numpy as np


class ProgressOracle:
    """G(s) = (s[dim] − low) / (high − low), clipped to [0, 1], with optional evaluation noise.

    Args:
        low, high: the values of ``s[dim]`` at the start and at the goal.
        noise: q, probability that each evaluation returns a uniformly random score instead.
        rng: source of the noise (required when ``noise > 0``).
    """

    def __init__(self, low: float, high: float, dim: int = 0, noise: float = 0.0,
                 rng: np.random.Generator | None = None) -> None:
        if high <= low:
            raise ValueError("ProgressOracle needs high > low")
        if not 0.0 <= noise <= 1.0:
            raise ValueError("noise must lie in [0, 1]")
        self.low, self.high, self.dim, self.noise = float(low), float(high), dim, noise
        self.rng = rng or np.random.default_rng(0)

    def score(self, states: np.ndarray) -> np.ndarray:
        """array (N, d) -> array (N,)."""
        states = np.asarray(states, dtype=np.float64)
        g = np.clip((states[:, self.dim] - self.low) / (self.high - self.low), 0.0, 1.0)
        if self.noise > 0:
            wrong = self.rng.random(g.shape) < self.noise
            g = np.where(wrong, self.rng.random(g.shape), g)
        return g
