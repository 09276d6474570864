"""Which nodes are salient (§5.3.2, §5.4): counterfactual avoidance (option 1) or asking an expert (option 2).

Option 1: for each node, search many sampled interventions (where along the rollout, which direction)
for the *successful* rollout that stays farthest from the node's centre; if it avoids the node (never
inside its ball), the node was not needed — not salient. Only successful rollouts compete: a rollout that
stalls or wanders off avoids every node trivially, so "farthest overall" would always pick a failure and
call every node salient. (The thesis ranks candidates with the task model and then checks success in the
world; here model and world coincide, so ranking among predicted successes is the same check.) The rollouts come from
an :class:`AvoidanceSimulator` (the task's model; here the known 2-D dynamics), so this module does not
depend on the state space.

Option 2: draw states from a node with ``sample_limitedExp`` and ask a :class:`SalienceOracle` "is going
through this node necessary?". :class:`RegionExpert` is the simulated expert of §5.4 (it averages the
samples and checks the region of interest); a human answering from decoded images implements the same
protocol later.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from skillweave.core.validation import InvalidInputError


def sample_limited_exp(center: np.ndarray, radius: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``sample_limitedExp`` of §5.4: c + dist·v, v a uniform unit direction, dist ~ Exp(scale=r) redrawn
    until dist < r (a truncated exponential). Returns shape (n, d); a zero-radius node gives its centre."""
    c = np.asarray(center, dtype=np.float64)
    v = rng.normal(size=(n, c.shape[0]))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    if radius <= 0:
        return np.repeat(c[None], n, axis=0)
    dist = rng.exponential(radius, size=n)
    bad = dist >= radius
    while bad.any():  # P(Exp(r) < r) = 1 − e⁻¹, so a few redraws suffice
        dist[bad] = rng.exponential(radius, size=int(bad.sum()))
        bad = dist >= radius
    return c + dist[:, None] * v


class SalienceOracle(Protocol):
    """Answers "is going through this node necessary to complete the task?" from states sampled in it."""

    def is_salient(self, node_index: int, samples: np.ndarray) -> bool:
        """samples: shape (n, d) node-space states (a human sees them decoded as images)."""
        ...


class RegionExpert:
    """Simulated expert: salient iff the mean of the samples lies in some region of interest.

    Args:
        centers: region centres, shape (m, d).
        radius: region radius.
    """

    def __init__(self, centers: np.ndarray, radius: float):
        self.centers = np.atleast_2d(np.asarray(centers, dtype=np.float64))
        self.radius = float(radius)
        self.n_questions = 0

    def is_salient(self, node_index: int, samples: np.ndarray) -> bool:
        self.n_questions += 1
        mean = np.asarray(samples).mean(axis=0)
        return bool(np.min(np.linalg.norm(self.centers - mean, axis=1)) <= self.radius)


def salience_by_query(
    centers: np.ndarray, radii: np.ndarray, oracle: SalienceOracle, n_samples: int, rng: np.random.Generator
) -> np.ndarray:
    """Option 2: ask the oracle about every node. Returns salient flags, shape (n_nodes,)."""
    if n_samples < 1:
        raise InvalidInputError(f"n_samples must be >= 1, got {n_samples}")
    return np.array(
        [
            oracle.is_salient(i, sample_limited_exp(c, float(r), n_samples, rng))
            for i, (c, r) in enumerate(zip(centers, radii))
        ],
        dtype=bool,
    )


class AvoidanceSimulator(Protocol):
    """Rolls out the policy under sampled interventions."""

    def rollout(self, n: int, centers: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Sample n interventions and roll them out.

        Returns:
            min_dist: closest approach of each rollout to each node centre, shape (n, n_nodes).
            success: whether each rollout solved the task, shape (n,).
        """
        ...


@dataclass
class AvoidanceResult:
    """Args:
    salient: shape (n_nodes,).
    clearance: best successful rollout's closest approach minus the node radius (> 0: avoided; −inf when
        no rollout succeeded), shape (n_nodes,).
    success: whether any rollout succeeded, shape (n_nodes,).
    n_candidates: interventions searched.
    """

    salient: np.ndarray
    clearance: np.ndarray
    success: np.ndarray
    n_candidates: int


def salience_by_avoidance(
    centers: np.ndarray,
    radii: np.ndarray,
    simulator: AvoidanceSimulator,
    n_candidates: int,
    rng: np.random.Generator,
    chunk: int = 20_000,
) -> AvoidanceResult:
    """Option 1: per node, the successful sampled rollout that stays farthest from the node's centre; the
    node is not salient iff it avoids the node (no successful rollout: salient)."""
    if n_candidates < 1:
        raise InvalidInputError(f"n_candidates must be >= 1, got {n_candidates}")
    m = centers.shape[0]
    best = np.full(m, -np.inf)
    best_success = np.zeros(m, dtype=bool)
    done = 0
    while done < n_candidates:
        n = min(chunk, n_candidates - done)
        min_dist, success = simulator.rollout(n, centers, rng)
        if success.any():
            ok = min_dist[success]
            val = ok.max(axis=0)
            better = val > best
            best[better] = val[better]
            best_success |= better
        done += n
    clearance = best - radii
    salient = ~((clearance > 0) & best_success)
    return AvoidanceResult(salient=salient, clearance=clearance, success=best_success, n_candidates=done)
