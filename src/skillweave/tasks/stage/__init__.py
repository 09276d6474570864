"""StageTask: the fast pick → transport → insert image testbed of §3.3 (learned composition), its scripted
demonstrator and skill library.

``import skillweave.envs`` registers ``skillweave/StageTask-v0``. The skill library (``library``) needs torch
and is imported on its own.
"""

from __future__ import annotations

from skillweave.tasks.stage.demonstrator import DemonstratorConfig, demonstrate
from skillweave.tasks.stage.env import IMAGE_KEY, NOMINAL_SLOT, STATE_KEY, StageTaskConfig, StageTaskEnv

ENV_ID = "skillweave/StageTask-v0"  # registered with the other ids by ``skillweave.envs`` (its entry point)

__all__ = [
    "ENV_ID",
    "IMAGE_KEY",
    "NOMINAL_SLOT",
    "STATE_KEY",
    "DemonstratorConfig",
    "StageTaskConfig",
    "StageTaskEnv",
    "demonstrate",
]
