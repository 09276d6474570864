"""Goal scorers over planning states built from an estimator that reads observations."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from skillweave.core.interfaces import GoalScorer
from skillweave.core.validation import InvalidInputError
from skillweave.scoring.gse import GoalScoreEstimator


class DecodedGoalScorer:
    """Score latent planning states by rendering them (e.g. with the shared VAE decoder) and scoring the
    images with an image Goal Score Estimator — the thesis's "render the expected scene" route.

    Args:
        gse: an estimator over image feature ``key``.
        decode: latents, shape (N, d) → images, shape (N, H, W, C) uint8.
        key: the image feature key of ``gse``.
    """

    def __init__(self, gse: GoalScoreEstimator, decode: Callable[[np.ndarray], np.ndarray], key: str) -> None:
        self.gse, self.decode, self.key = gse, decode, key

    def score(self, states: np.ndarray) -> np.ndarray:
        """array (N, d) → array (N,)."""
        return self.gse.score({self.key: self.decode(np.asarray(states))})


class ViewEnsembleScorer:
    """Mean of per-view Goal Score Estimators, each reading its own columns of the planning state.

    With a few demonstrations, one estimator over the concatenated latents of every camera tends to key
    on whichever view separates the demonstrations' frames best and to extrapolate badly elsewhere;
    estimators trained per view and averaged keep each view's own ordering of progress.

    Args:
        members: ``(scorer, columns)`` pairs; ``columns`` (a slice or an index array) selects the scorer's
            input from a planning state, shape (N, d).
        weights: one non-negative weight per member (default: equal).
    """

    def __init__(self, members: Sequence[tuple[GoalScorer, slice | np.ndarray]],
                 weights: Sequence[float] | None = None) -> None:
        if not members:
            raise InvalidInputError("ViewEnsembleScorer needs at least one (scorer, columns) member")
        w = np.ones(len(members)) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != (len(members),) or np.any(w < 0) or w.sum() <= 0:
            raise InvalidInputError(f"weights must be {len(members)} non-negative numbers with a positive sum, "
                                    f"got {weights!r}")
        self.members, self.weights = list(members), w / w.sum()

    def score(self, states: np.ndarray) -> np.ndarray:
        """array (N, d) → array (N,): the weighted mean of the members' scores."""
        s = np.asarray(states)
        if s.ndim != 2:
            raise InvalidInputError(f"states must have shape (N, d), got {s.shape}")
        return sum(w * np.asarray(g.score(s[:, cols]), dtype=np.float64)
                   for w, (g, cols) in zip(self.weights, self.members))
