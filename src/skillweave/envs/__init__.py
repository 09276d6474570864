"""Gymnasium environments; importing this package registers them under the ``skillweave/`` namespace."""

from __future__ import annotations

import gymnasium as gym

_ENVS = {
    # tasks' own environments, by entry-point string (no import: envs sits below tasks)
    "skillweave/RandomWalk-v0": "skillweave.tasks.random_walk.env:RandomWalkEnv",
    "skillweave/StageTask-v0": "skillweave.tasks.stage.env:StageTaskEnv",
    "skillweave/GearAssembly-v0": "skillweave.tasks.gear.env:GearAssemblyEnv",
    "skillweave/Navigation2D-v0": "skillweave.envs.navigation2d:Navigation2DEnv",
}


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent); also the ``gymnasium.envs`` entry point."""
    for env_id, entry in _ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry)


register_envs()
