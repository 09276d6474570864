"""Detour task: a point robot must leave the straight line to its goal, because the straight line runs into
a pocket (walls open only towards the start). Greedy Eq. 10 with a GSE learned from demonstrations walks
into the pocket by construction; escaping needs a regressive skill (back out west, or north away from the
goal's row) first. See :mod:`skillweave.tasks.detour.env` for the geometry."""

from skillweave.tasks.detour.demonstrator import DEMO_SEQUENCE, demonstrate
from skillweave.tasks.detour.encoder import DetourEncoder
from skillweave.tasks.detour.env import GOAL, START, DetourEnv
from skillweave.tasks.detour.library import Dock, Move, make_library
from skillweave.tasks.detour.metrics import progress_per_activation, wasted_activations

__all__ = ["DEMO_SEQUENCE", "GOAL", "START", "DetourEncoder", "DetourEnv", "Dock", "Move", "demonstrate",
           "make_library", "progress_per_activation", "wasted_activations"]
