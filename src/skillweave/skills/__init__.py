"""Skill libraries: plan-playing, DMP, motion-planning, neural, random-walk, gear and LfII skills."""

from skillweave.skills.lfii import LfiiSkill

__all__ = ["LfiiSkill"]
