"""Diagnostics of a progress estimator: rank correlation and mixture interval coverage."""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr

from skillweave.core.interfaces import ScoreDistribution


def spearman(pred: np.ndarray, target: np.ndarray) -> float:
    """Spearman ρ between two 1-D arrays (NaN when either is constant)."""
    if len(pred) < 2 or np.ptp(pred) == 0 or np.ptp(target) == 0:
        return float("nan")
    return float(spearmanr(pred, target).statistic)


def mixture_interval(dist: ScoreDistribution, level: float = 0.9, grid: int = 801) -> tuple[np.ndarray, np.ndarray]:
    """Central ``level`` interval of each 1-D mixture, from its CDF on a grid over [−0.5, 1.5].

    Returns:
        (lower, upper), each array of shape (N,).
    """
    from scipy.special import ndtr

    g = np.linspace(-0.5, 1.5, grid)
    z = (g[None, None, :] - dist.means[..., None]) / np.maximum(dist.scales[..., None], 1e-9)
    cdf = (dist.weights[..., None] * ndtr(z)).sum(1)  # (N, grid)
    a = (1 - level) / 2
    lo = g[np.clip((cdf < a).sum(1), 0, grid - 1)]
    hi = g[np.clip((cdf < 1 - a).sum(1), 0, grid - 1)]
    return lo, hi


def coverage(dist: ScoreDistribution, target: np.ndarray, level: float = 0.9) -> float:
    """Fraction of targets inside the central ``level`` interval of their predicted mixture."""
    lo, hi = mixture_interval(dist, level)
    return float(np.mean((target >= lo) & (target <= hi)))


def mixture_nll(dist: ScoreDistribution, target: np.ndarray) -> float:
    """Mean negative log-likelihood of targets (N,) under their mixtures."""
    s = np.maximum(dist.scales, 1e-9)
    comp = -0.5 * ((target[:, None] - dist.means) / s) ** 2 - np.log(s) - 0.5 * np.log(2 * np.pi)
    m = comp.max(1, keepdims=True)
    lp = m[:, 0] + np.log((dist.weights * np.exp(comp - m)).sum(1) + 1e-300)
    return float(-lp.mean())
