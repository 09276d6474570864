"""Inspection: a camera-observed Franka Panda visits four parts of an assembly in order (thesis §5.4, Fig 34).

The environment (static or moving parts), the noisy scripted expert and a keyboard teleoperation demonstrator
(the ``Demonstrator`` protocol of :mod:`skillweave.interact.demonstrators`), and Table 10's minimum-distance
metric. Importing this package registers ``skillweave/Inspection-v0``.
"""

from __future__ import annotations

import skillweave.envs  # noqa: F401  (importing it registers every skillweave/ id)
from skillweave.tasks.inspection.demonstrator import (
    KEY_DIRECTIONS,
    KEY_NAMES,
    InspectionExpert,
    InspectionKeyInput,
    KeyboardInspection,
    SimulatedInspectionKeys,
    key_action,
    next_inspection_point,
)
from skillweave.tasks.inspection.env import (
    N_PARTS,
    PART_NAMES,
    PART_RGBA,
    InspectionConfig,
    InspectionEnv,
)
from skillweave.tasks.inspection.metrics import min_part_distances
from skillweave.tasks.inspection.wrappers import FilmEpisodes, FixedAssembly, HoldAtLastPart

ENV_ID = "skillweave/Inspection-v0"  # registered by skillweave.envs, the one list of ids

__all__ = [
    "ENV_ID",
    "KEY_DIRECTIONS",
    "KEY_NAMES",
    "N_PARTS",
    "PART_NAMES",
    "PART_RGBA",
    "FilmEpisodes",
    "FixedAssembly",
    "HoldAtLastPart",
    "InspectionConfig",
    "InspectionEnv",
    "InspectionExpert",
    "InspectionKeyInput",
    "KeyboardInspection",
    "SimulatedInspectionKeys",
    "key_action",
    "min_part_distances",
    "next_inspection_point",
]
