"""Goal scorers over planning states built from an estimator that reads observations."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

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
