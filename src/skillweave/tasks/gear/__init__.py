"""Gear assembly (thesis §3.4.2, §3.5.2): a MuJoCo Franka Panda picks a compound gear from a tray and inserts
it on a peg; MP / DMP / CNN skills for pick-up, move and insert, composed over image latents.

- :mod:`~skillweave.tasks.gear.env`: the Gymnasium environment (``skillweave/GearAssembly-v0``);
- :mod:`~skillweave.tasks.gear.kinematics`: IK, collision checking and the sub-task targets;
- :mod:`~skillweave.tasks.gear.demonstrator`: the scripted teleoperation-like demonstrator;
- :mod:`~skillweave.tasks.gear.library`: the nine skills behind the safety shield, the composer settings;
- :mod:`~skillweave.tasks.gear.encoder`: the planning state [z_head, z_wrist, z_insert];
- :mod:`~skillweave.tasks.gear.models`: training, loading, and the shipped model set with its manifest;
- :mod:`~skillweave.tasks.gear.metrics`: predicates, Table 2's trials and the summaries;
- :mod:`~skillweave.tasks.gear.figures`: Fig 20, the run video and a recorded composed run.

Importing this package registers ``skillweave/GearAssembly-v0``.
"""

from __future__ import annotations

import skillweave.envs  # noqa: F401  (importing it registers every skillweave/ id)
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv

ENV_ID = "skillweave/GearAssembly-v0"  # registered by skillweave.envs, the one list of ids

__all__ = ["ENV_ID", "GearAssemblyConfig", "GearAssemblyEnv"]
