"""KeyDoor: a discrete-state long-horizon grid task (key, locked door, goal room) and its skill library.

Importing this package registers ``skillweave/KeyDoor-v0``.
"""

from __future__ import annotations

import gymnasium as gym

from skillweave.tasks.keydoor.demonstrator import demonstrate, demonstrations
from skillweave.tasks.keydoor.env import STATE_KEY, KeyDoorConfig, KeyDoorEnv, shortest_path
from skillweave.tasks.keydoor.library import SKILL_NAMES, TASK_SEQUENCE, make_library

ENV_ID = "skillweave/KeyDoor-v0"
if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="skillweave.tasks.keydoor.env:KeyDoorEnv")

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
