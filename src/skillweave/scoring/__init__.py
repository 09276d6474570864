"""Goal Score Estimator (MDN over task progress) and its diagnostics."""

from skillweave.scoring.adapters import DecodedGoalScorer, ViewEnsembleScorer
from skillweave.scoring.combine import SpecificationTerm, WeightedScorer
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.scoring.metrics import coverage, mixture_interval, mixture_nll, spearman

__all__ = [
    "DecodedGoalScorer",
    "GSEConfig",
    "GoalScoreEstimator",
    "SpecificationTerm",
    "ViewEnsembleScorer",
    "WeightedScorer",
    "coverage",
    "mixture_interval",
    "mixture_nll",
    "spearman",
]
