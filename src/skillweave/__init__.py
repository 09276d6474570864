"""skillweave: composing diverse robot skills from a few demonstrations.

Parts (thesis "Composing Diverse Policies for Long-Horizon Tasks"):
``compose`` (ch. 3, Eq. 10), ``specify`` (ch. 4) and ``interact`` (ch. 5, LfII).

The names a user's own task needs are importable from here (``from skillweave import Composer, Skill,
GymStateEncoder, GoalScoreEstimator, ...``); each is loaded on first use, so ``import skillweave`` stays
cheap (no torch until a learned model is asked for).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "skillweave.core": ("Skill", "SkillResult", "SkillStatus", "Episode", "GymStateEncoder", "StateSpec",
                        "IdentityEncoder", "KeyEncoder"),
    "skillweave.compose": ("Composer", "ComposerConfig", "ComposedSkill", "Trace", "run_activation"),
    "skillweave.dynamics": ("Activations", "ExplorationSchedule", "InitiationModel", "MLPOutcomeModel",
                            "OutcomeConfig", "RetrievalModel", "collect_activations", "run_sequence"),
    "skillweave.scoring": ("GoalScoreEstimator", "GSEConfig", "SpecificationTerm", "WeightedScorer"),
    "skillweave.skills": ("LfiiSkill", "SpecificationGuard"),
    "skillweave.specify.validity": ("PathValidity",),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'skillweave' has no attribute {name!r}")
