"""Initiation sets on planning states, learned from where the skills could and could not start.

A skill's ``can_start`` reads the environment observation; a lookahead over predicted planning states
needs I_ω as a function of the planning state instead. :class:`InitiationModel` estimates it by
k-nearest-neighbour voting over the decision points a rollout collection visited (at each one, every
skill's ``can_start`` was evaluated on the real observation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from skillweave.core.validation import InvalidInputError


@dataclass
class InitiationData:
    """Decision points: ``states`` (N, d) planning states, ``applicable`` (N, n_skills) bools, ``names``."""

    states: np.ndarray
    applicable: np.ndarray
    names: list[str]

    def __post_init__(self) -> None:
        self.states = np.asarray(self.states, np.float64).reshape(len(self.states), -1)
        self.applicable = np.asarray(self.applicable, bool).reshape(len(self.states), len(self.names))


class InitiationModel:
    """P(I_ω(s)) on planning states by k-NN vote (distance in units of the states' per-dimension std).

    Args:
        data: the decision points of a rollout collection.
        k: neighbours voting.
        threshold: the vote share at which a skill counts as applicable.
    """

    def __init__(self, data: InitiationData, k: int = 5, threshold: float = 0.5) -> None:
        if len(data.states) == 0:
            raise InvalidInputError("InitiationModel needs at least one decision point")
        self.data, self.k, self.threshold = data, min(k, len(data.states)), threshold
        self.scale = data.states.std(0) + 1e-6
        self.index = {n: i for i, n in enumerate(data.names)}

    def proba(self, states: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """(N, d) → (N, len(names)) vote shares; a skill the data never saw counts as always applicable."""
        s = np.asarray(states, np.float64)
        if s.ndim != 2 or s.shape[1] != self.data.states.shape[1]:
            raise InvalidInputError(f"initiation states must be (N, {self.data.states.shape[1]}), got {s.shape}")
        d2 = (((s[:, None, :] - self.data.states[None]) / self.scale) ** 2).sum(-1)
        nn = np.argpartition(d2, self.k - 1, axis=1)[:, : self.k] if self.k < d2.shape[1] else np.argsort(d2, 1)
        out = np.ones((len(s), len(names)))
        for j, n in enumerate(names):
            if n in self.index:
                out[:, j] = self.data.applicable[nn, self.index[n]].mean(1)
        return out

    def applicable(self, states: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """(N, d) → (N, len(names)) bools."""
        return self.proba(states, names) >= self.threshold
