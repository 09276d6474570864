"""The hierarchical controller (thesis ch. 3, Eq. 10): lookahead composition of diverse skills."""

from skillweave.compose.composer import (
    ActivationRun,
    Composer,
    ComposerConfig,
    Decision,
    NoApplicableSkillError,
    run_activation,
)
from skillweave.compose.nested import ComposedSkill
from skillweave.compose.planning import BeamPlanner, MCTSPlanner, PlanResult
from skillweave.compose.trace import DecisionRecord, Outcome, Trace, plot_trace

__all__ = [
    "ActivationRun",
    "BeamPlanner",
    "ComposedSkill",
    "Composer",
    "ComposerConfig",
    "Decision",
    "DecisionRecord",
    "MCTSPlanner",
    "NoApplicableSkillError",
    "Outcome",
    "PlanResult",
    "Trace",
    "plot_trace",
    "run_activation",
]
