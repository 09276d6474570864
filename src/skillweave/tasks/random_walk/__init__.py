"""Sutton's random walk (thesis §3.4.1): the env, the five thesis controllers with analytic dynamics, an
oracle composer, a scripted walker's demonstrations and learned models of the walk.

``import skillweave.envs`` registers ``skillweave/RandomWalk-v0``.
"""

from __future__ import annotations

from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import (
    THESIS_SKILLS,
    RandomWalkDynamics,
    RandomWalkSkill,
    RandomWalkSkillSpec,
    make_thesis_skills,
    oracle_composer,
)

ENV_ID = "skillweave/RandomWalk-v0"  # registered with the other ids by ``skillweave.envs`` (its entry point)

__all__ = [
    "ENV_ID",
    "THESIS_SKILLS",
    "RandomWalkDynamics",
    "RandomWalkEnv",
    "RandomWalkSkill",
    "RandomWalkSkillSpec",
    "make_thesis_skills",
    "oracle_composer",
]
