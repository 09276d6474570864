"""Dynamics for skills that know their own future (a motion planner knows its trajectory)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skillweave.core.validation import InvalidInputError

StepFn = Callable[[np.ndarray, np.random.Generator], np.ndarray]


class AnalyticDynamics:
    """``Dynamics`` from a known one-step map over planning states, plus optional Gaussian noise.

    Args:
        step: ``step(states (N, d), rng) -> next states (N, d)``; may itself be stochastic.
        noise_std: std of Gaussian noise added to each predicted step (0: none).
    """

    def __init__(self, step: StepFn, noise_std: float = 0.0) -> None:
        self.step, self.noise_std = step, float(noise_std)

    def sample(self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """states (B, d) → (B, n_samples, n_steps, d)."""
        s = np.asarray(states, dtype=np.float64)
        if s.ndim != 2:
            raise InvalidInputError(f"dynamics states must have shape (B, d), got {s.shape}")
        b, d = s.shape
        x = np.repeat(s, n_samples, axis=0)
        out = np.empty((n_steps, b * n_samples, d))
        for t in range(n_steps):
            x = np.asarray(self.step(x, rng), dtype=np.float64).reshape(b * n_samples, d)
            if self.noise_std > 0:
                x = x + rng.normal(0.0, self.noise_std, x.shape)
            out[t] = x
        return out.transpose(1, 0, 2).reshape(b, n_samples, n_steps, d)
