"""Gymnasium environments; importing this package registers them under the ``skillweave/`` namespace.

An installed skillweave also registers them whenever Gymnasium is imported (``_skillweave_gymnasium_hook``,
armed by the ``skillweave-gymnasium.pth`` the wheel puts in site-packages), so a fresh interpreter can
``gym.make("skillweave/GearAssembly-v0")`` without importing skillweave first.
"""

from __future__ import annotations

import gymnasium as gym

# Every id skillweave registers, by entry-point string: registering imports neither the tasks (envs sits below
# them) nor MuJoCo or torch; gym.make imports the class.
ENVS = {
    "skillweave/RandomWalk-v0": "skillweave.tasks.random_walk.env:RandomWalkEnv",
    "skillweave/StageTask-v0": "skillweave.tasks.stage.env:StageTaskEnv",
    "skillweave/GearAssembly-v0": "skillweave.tasks.gear.env:GearAssemblyEnv",
    "skillweave/Inspection-v0": "skillweave.tasks.inspection.env:InspectionEnv",
    "skillweave/KeyDoor-v0": "skillweave.tasks.keydoor.env:KeyDoorEnv",
    "skillweave/Navigation2D-v0": "skillweave.envs.navigation2d:Navigation2DEnv",
}


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    for env_id, entry in ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry)


register_envs()
