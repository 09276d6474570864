"""Contracts shared by every part of skillweave; imports nothing else of ours."""

from skillweave.core.interfaces import (
    BatchableDynamics,
    Dynamics,
    GoalScorer,
    IdentityEncoder,
    KeyEncoder,
    ScoreDistribution,
    StateEncoder,
)
from skillweave.core.skill import Skill, SkillResult, SkillStatus
from skillweave.core.validation import InvalidInputError, SkillSpaceError, check_finite, check_shape

__all__ = [
    "BatchableDynamics",
    "Dynamics",
    "GoalScorer",
    "IdentityEncoder",
    "InvalidInputError",
    "KeyEncoder",
    "ScoreDistribution",
    "Skill",
    "SkillResult",
    "SkillSpaceError",
    "SkillStatus",
    "StateEncoder",
    "check_finite",
    "check_shape",
]
