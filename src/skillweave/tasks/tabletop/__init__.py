"""Tabletop pick-and-place (issue 21 part 2): carry an object across a kitchen table by one of several routes
that pass the scene's items differently; a user type's specification decides which routes are acceptable."""

from skillweave.tasks.tabletop.demonstrator import GSE_DIMS, demonstrate, sequences
from skillweave.tasks.tabletop.env import GOAL, START, TabletopEnv, apex_path, chord_offset
from skillweave.tasks.tabletop.library import ROUTES, Pick, Place, Route, make_library

DEMO_SEQUENCE = ("pick", "direct_route", "place")

__all__ = ["DEMO_SEQUENCE", "GOAL", "GSE_DIMS", "ROUTES", "START", "Pick", "Place", "Route", "TabletopEnv",
           "apex_path", "chord_offset", "demonstrate", "make_library", "sequences"]
