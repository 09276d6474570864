import itertools

import numpy as np
import pytest

from skillweave.skills.motion_planning import JointSpacePlanner, PlannerConfig, PlanningFailure, densify, string_pull
from skillweave.tasks.gear.env import HOME_Q, TABLE_Z, GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import R_DOWN, GearKinematics, GearSkillConfig
from skillweave.tasks.gear.library import mp_skill


@pytest.fixture(scope="module")
def setup():
    env = GearAssemblyEnv(GearAssemblyConfig(render=False))
    obs, _ = env.reset(seed=0)
    kin = GearKinematics(PlannerConfig(seed=0))
    kin.sync(obs)
    return env, obs, kin


def test_ik_reaches_a_pose(setup):
    _, _, kin = setup
    target = np.array([0.0, -0.1, TABLE_Z + 0.1])
    q = kin.ik(target, HOME_Q)
    np.testing.assert_allclose(kin.grip_pos(q), target, atol=2e-3)


def test_rrt_connect_path_is_collision_free_and_dense(setup):
    _, obs, kin = setup
    q0 = np.asarray(obs["observation.state"][:7], float)
    goal = kin.ik(np.array([0.05, 0.15, TABLE_Z + 0.06]), q0)
    path = kin.planner.plan(q0, goal)
    np.testing.assert_allclose(path[-1], goal, atol=1e-9)
    steps = np.abs(np.diff(np.vstack([q0, path]), axis=0)).max(axis=1)
    assert steps.max() <= kin.planner.config.max_joint_step + 1e-9
    assert all(kin.checker.is_valid(q) for q in path[:: max(1, len(path) // 20)])


def test_goal_in_collision_is_a_planning_failure(setup):
    _, obs, kin = setup
    q0 = np.asarray(obs["observation.state"][:7], float)
    inside_table = kin.ik(np.array([0.0, 0.0, TABLE_Z + 0.12]), q0)
    inside_table = np.array(inside_table)
    inside_table[1] += 0.9  # fold the arm down through the table
    with pytest.raises(PlanningFailure, match="collision"):
        kin.planner.plan(q0, inside_table)


class _WallChecker:
    """Joint 1 in (-0.1, 0.1) is forbidden: the space is cut in two, so no path exists."""

    def is_valid(self, q):
        return not -0.1 < q[0] < 0.1


def test_no_path_within_the_budget_raises():
    lo, hi = -np.full(7, 2.5), np.full(7, 2.5)
    planner = JointSpacePlanner(_WallChecker(), lo, hi, PlannerConfig(max_checks=3000))
    with pytest.raises(PlanningFailure, match="no path"):
        planner.plan(np.r_[-0.5, np.zeros(6)], np.r_[0.5, np.zeros(6)])


def test_mp_skill_records_a_planning_failure(setup):
    env, obs, _ = setup
    kin = GearKinematics(PlannerConfig(max_checks=3000))
    kin.planner.checker = _WallChecker()  # nothing reachable across the wall
    obs, _ = env.reset(seed=0)
    obs = dict(obs)
    state = obs["observation.state"].copy()
    state[0] = 0.5  # the pre-grasp (joint 1 < 0) lies across the wall
    obs["observation.state"] = state
    sk = mp_skill("MP_pick", "pick", kin, GearSkillConfig())
    sk.on_selected(obs, np.random.default_rng(0))
    res = sk.result()
    assert res.status.value == "failure" and "planning failed" in res.message
    a = sk.step(obs)  # holds still rather than moving
    np.testing.assert_allclose(a[:7], state[:7])


def test_densify_limits_the_step():
    w = np.array([[0.0] * 7, [1.0] + [0.0] * 6])
    d = densify(w, 0.1)
    assert len(d) == 10 and np.allclose(d[-1], w[-1])
    assert R_DOWN.shape == (3, 3)


class _PillarChecker:
    """A pillar around joint 1 = 0 for |joint 2| < 0.5: the straight motion is blocked, a detour is not."""

    def is_valid(self, q):
        return not (-0.1 < q[0] < 0.1 and abs(q[1]) < 0.5)


def test_rrt_connect_detours_within_a_check_budget_and_string_pulls():
    lo, hi = -np.full(7, 1.0), np.full(7, 1.0)
    planner = JointSpacePlanner(_PillarChecker(), lo, hi, PlannerConfig(max_checks=50_000, seed=0))
    a, b = np.r_[-0.5, np.zeros(6)], np.r_[0.5, np.zeros(6)]
    path = planner.plan(a, b)
    assert 0 < planner.last_planning_checks <= 50_000 + 100
    assert all(_PillarChecker().is_valid(q) for q in path)
    assert np.abs(path[:, 1]).max() >= 0.5  # it went round the pillar
    np.testing.assert_allclose(path[-1], b, atol=1e-9)


def test_direct_motion_needs_no_sampling(setup):
    _, obs, kin = setup
    q0 = np.asarray(obs["observation.state"][:7], float)
    goal = q0 + 0.05
    path = kin.planner.plan(q0, goal)
    assert kin.planner.last_planning_checks == 0  # straight, without RRT-Connect
    np.testing.assert_allclose(path, densify(np.stack([q0, goal]), kin.planner.config.max_joint_step))


def test_string_pull_is_deterministic_and_keeps_validity():
    pts = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [2.0, 0.0]])

    def ok(a, b):  # a wall on the x axis between x = 0.5 and 1.5 at y < 0.5
        t = np.linspace(0, 1, 50)[:, None]
        seg = a + t * (b - a)
        return not ((seg[:, 0] > 0.5) & (seg[:, 0] < 1.5) & (seg[:, 1] < 0.5)).any()

    out = string_pull(pts, ok)
    assert np.array_equal(out, string_pull(pts, ok))
    assert len(out) < len(pts) and np.array_equal(out[0], pts[0]) and np.array_equal(out[-1], pts[-1])
    assert all(ok(a, b) for a, b in itertools.pairwise(out))
