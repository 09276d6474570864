"""Contracts shared by every part of skillweave; imports nothing else of ours."""

from skillweave.core.episode import ACTION, STATE, Episode, check_episodes
from skillweave.core.interfaces import (
    BatchableDynamics,
    Dynamics,
    GoalScorer,
    IdentityEncoder,
    KeyEncoder,
    OutcomeModel,
    OutcomeStatus,
    ScoreDistribution,
    StateEncoder,
    StateSpec,
)
from skillweave.core.observation import GymStateEncoder
from skillweave.core.skill import Skill, SkillResult, SkillStatus
from skillweave.core.validation import InvalidInputError, SkillSpaceError, check_finite, check_shape

__all__ = [
    "ACTION",
    "STATE",
    "BatchableDynamics",
    "Dynamics",
    "Episode",
    "GoalScorer",
    "GymStateEncoder",
    "IdentityEncoder",
    "InvalidInputError",
    "KeyEncoder",
    "OutcomeModel",
    "OutcomeStatus",
    "ScoreDistribution",
    "Skill",
    "SkillResult",
    "SkillSpaceError",
    "SkillStatus",
    "StateEncoder",
    "StateSpec",
    "check_episodes",
    "check_finite",
    "check_shape",
]
