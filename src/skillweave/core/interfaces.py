"""Model interfaces the composer plans with: dynamics D_ω, goal scorer G and the state encoder.

All arrays are NumPy at these boundaries; learned models convert internally. A *planning state* is a
vector s ∈ R^d in the space shared by every skill's dynamics and the goal scorer (a VAE latent, a
joint-state vector, or the random walk's position).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Dynamics(Protocol):
    """Stochastic forward model D_ω of one skill over planning states."""

    def sample(
        self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator
    ) -> np.ndarray:
        """Roll the skill's dynamics forward.

        Args:
            states: array, shape (batch, d), start planning states.
            n_steps: horizon n.
            n_samples: S samples per start state.
            rng: source of randomness (learned models seed torch from it).

        Returns:
            array, shape (batch, n_samples, n_steps, d): predicted states s_{t+1..t+n}.
        """
        ...


@runtime_checkable
class BatchableDynamics(Dynamics, Protocol):
    """Dynamics whose models of several skills can be rolled out in one vectorised call.

    Models with equal ``batch_key`` are grouped by the composer and passed together to
    ``sample_many`` (e.g. stacked MLP weights evaluated with one batched matmul per step).
    """

    @property
    def batch_key(self) -> Any: ...

    @classmethod
    def sample_many(
        cls,
        models: Sequence[BatchableDynamics],
        states: np.ndarray,
        n_steps: int,
        n_samples: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """Returns array, shape (n_models, batch, n_samples, n_steps, d)."""
        ...


@dataclass(frozen=True)
class ScoreDistribution:
    """A mixture over progress g ∈ [0, 1] per state: weights, means, scales each (N, K)."""

    weights: np.ndarray
    means: np.ndarray
    scales: np.ndarray

    def mean(self) -> np.ndarray:
        """array, shape (N,): the mixture mean."""
        return (self.weights * self.means).sum(axis=-1)


@runtime_checkable
class GoalScorer(Protocol):
    """Goal Score Estimator G: progress of a planning state towards the task goal, in [0, 1]."""

    def score(self, states: np.ndarray) -> np.ndarray:
        """array (N, d) -> array (N,): expected progress."""
        ...


@runtime_checkable
class StateEncoder(Protocol):
    """Maps an environment observation (S*) to the planning state used by dynamics and scorer."""

    def encode(self, observation: Any) -> np.ndarray:
        """Returns array, shape (d,)."""
        ...


class IdentityEncoder:
    """Planning state = the observation itself, flattened to float64."""

    def encode(self, observation: Any) -> np.ndarray:
        return np.atleast_1d(np.asarray(observation, dtype=np.float64)).reshape(-1)


class KeyEncoder:
    """Planning state = one entry of a dict observation (e.g. ``"observation.state"``)."""

    def __init__(self, key: str) -> None:
        self.key = key

    def encode(self, observation: Any) -> np.ndarray:
        if not isinstance(observation, dict) or self.key not in observation:
            keys = list(observation) if isinstance(observation, dict) else type(observation).__name__
            raise KeyError(f"KeyEncoder expected a dict observation with key {self.key!r}, got {keys}")
        return np.atleast_1d(np.asarray(observation[self.key], dtype=np.float64)).reshape(-1)
