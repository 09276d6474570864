"""KeyDoor: a discrete-state long-horizon grid task (key, locked door, goal room) and its skill library.

Importing this package registers ``skillweave/KeyDoor-v0``.
"""

from __future__ import annotations

import skillweave.envs  # noqa: F401  (importing it registers every skillweave/ id)
from skillweave.tasks.keydoor.demonstrator import demonstrate, demonstrations
from skillweave.tasks.keydoor.env import STATE_KEY, KeyDoorConfig, KeyDoorEnv, shortest_path
from skillweave.tasks.keydoor.library import SKILL_NAMES, TASK_SEQUENCE, make_library

ENV_ID = "skillweave/KeyDoor-v0"  # registered by skillweave.envs, the one list of ids

__all__ = [
    "ENV_ID",
    "SKILL_NAMES",
    "STATE_KEY",
    "TASK_SEQUENCE",
    "KeyDoorConfig",
    "KeyDoorEnv",
    "demonstrate",
    "demonstrations",
    "make_library",
    "shortest_path",
]
