"""Skill libraries: plan-playing, DMP, motion-planning, neural, gear and LfII skills, and the
specification guard.

The two chapter bridges are importable from here; they are loaded on first use so that importing one
light skill module does not pull in torch through ``specify``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["LfiiSkill", "SpecificationGuard"]


def __getattr__(name: str) -> Any:
    if name == "LfiiSkill":
        from skillweave.skills.lfii import LfiiSkill

        return LfiiSkill
    if name == "SpecificationGuard":
        from skillweave.skills.guard import SpecificationGuard

        return SpecificationGuard
    raise AttributeError(f"module 'skillweave.skills' has no attribute {name!r}")
