"""Goal Score Estimator (MDN over task progress) and its diagnostics."""

from skillweave.scoring.adapters import DecodedGoalScorer, ViewEnsembleScorer
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.scoring.metrics import coverage, mixture_interval, mixture_nll, spearman

__all__ = [
    "DecodedGoalScorer",
    "GSEConfig",
    "GoalScoreEstimator",
    "ViewEnsembleScorer",
    "coverage",
    "mixture_interval",
    "mixture_nll",
    "spearman",
]
