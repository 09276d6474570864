"""Model interfaces the composer plans with: dynamics D_ω, goal scorer G and the state encoder.

All arrays are NumPy at these boundaries; learned models convert internally. A *planning state* is a
vector s ∈ R^d in the space shared by every skill's dynamics and the goal scorer (a VAE latent, a
joint-state vector, or the random walk's position).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field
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


class OutcomeStatus(enum.IntEnum):
    """How an activation ends, as an outcome model predicts it (codes stored in arrays)."""

    SUCCESS = 0  # the skill's own termination fired
    FAILURE = 1  # the skill failed (raised, declared failure, or a shield stopped it)
    TIMEOUT = 2  # the step cap ended it


@dataclass(frozen=True)
class StateSpec:
    """Which planning-state dimensions are discrete, so models predict them as such.

    Args:
        dim: d.
        binary: indices of dimensions holding 0/1 flags (predicted as Bernoulli variables).
        categorical: index → number of classes; those dimensions hold integer codes 0..n-1.
        Every other dimension is continuous.
    """

    dim: int
    binary: tuple[int, ...] = ()
    categorical: dict[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.dim < 1:
            raise ValueError(f"StateSpec.dim must be >= 1, got {self.dim}")
        seen = list(self.binary) + list(self.categorical)
        if len(set(seen)) != len(seen):
            raise ValueError(f"StateSpec: a dimension is declared twice in binary/categorical: {sorted(seen)}")
        bad = [i for i in seen if not 0 <= i < self.dim]
        if bad:
            raise ValueError(f"StateSpec: dimensions {bad} are outside 0..{self.dim - 1}")
        small = {i: n for i, n in self.categorical.items() if n < 2}
        if small:
            raise ValueError(f"StateSpec: categorical dimensions need >= 2 classes, got {small}")

    @property
    def continuous(self) -> tuple[int, ...]:
        """Indices of the continuous dimensions."""
        discrete = set(self.binary) | set(self.categorical)
        return tuple(i for i in range(self.dim) if i not in discrete)

    def to_json(self) -> dict[str, Any]:
        return {"dim": self.dim, "binary": list(self.binary),
                "categorical": {str(k): v for k, v in self.categorical.items()}}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> StateSpec:
        return cls(int(d["dim"]), tuple(int(i) for i in d.get("binary", ())),
                   {int(k): int(v) for k, v in d.get("categorical", {}).items()})


@dataclass
class OutcomeSample:
    """Sampled ends of activations: ``end`` (B, S, d), ``status`` (B, S) :class:`OutcomeStatus` codes,
    ``duration`` (B, S) steps."""

    end: np.ndarray
    status: np.ndarray
    duration: np.ndarray


@runtime_checkable
class OutcomeModel(Dynamics, Protocol):
    """A multi-time option model: from where a skill starts, the joint distribution of where its activation
    ends, how it ends and how long it takes.

    ``sample(states, n_steps, ...)`` (the :class:`Dynamics` contract) returns paths whose last entry is the
    sampled end state, so the composer can score any outcome model like a step model; ``sample_outcome``
    adds the status and duration that the lookahead and the diagnostics read.
    """

    def sample_outcome(self, states: np.ndarray, n_samples: int, rng: np.random.Generator) -> OutcomeSample:
        """states (B, d) → :class:`OutcomeSample` with S = ``n_samples`` draws per state."""
        ...
