"""Table 2's trials on the real env with the MP skills: a sub-task from its common start state, and a
method's own pick -> move -> insert."""

import numpy as np
import pytest

from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import SUBTASKS, GearKinematics, GearSkillConfig
from skillweave.tasks.gear.library import mp_skill
from skillweave.tasks.gear.metrics import full_trial, gear_near_peg, start_state, subtask_trial


@pytest.fixture(scope="module")
def world():
    env = GearAssemblyEnv(GearAssemblyConfig(render=False))
    kin, cfg = GearKinematics(), GearSkillConfig()
    return env, {f"MP_{t}": mp_skill(f"MP_{t}", t, kin, cfg) for t in SUBTASKS}


def test_start_state_of_the_insert_has_the_gear_over_the_peg(world):
    env, lib = world
    obs, ok = start_state(env, 2, "insert", lib)
    assert ok and gear_near_peg(obs)
    obs, ok = start_state(env, 2, "pick", lib)
    assert ok and not gear_near_peg(obs)  # a pick starts from the reset: the gear is still in its tray


def test_subtask_and_full_trials_report_the_blocked_open_loop_insert(world):
    """Seed 6 leaves a 6-7 mm grasp offset: MP's open-loop insert is blocked, alone and in the full trial."""
    env, lib = world
    row = subtask_trial(env, lib, "MP", "insert", 6, np.random.default_rng(0))
    assert not row["success"] and row["status"] == "failure" and "guarded move stopped" in row["message"]
    assert abs(row["grasp_offset_mm"][0]) > 4.0 and len(row["grasp_offset_mm"]) == 2  # in the gripper plane
    full = full_trial(env, lib, "MP", 6, np.random.default_rng(0))
    assert full == {"success": False, "sequence": ["MP_pick", "MP_move", "MP_insert"],
                    "status": ["success", "success", "failure"]}
