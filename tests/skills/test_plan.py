"""The plan-playing skill's parts: a planner, a hold when planning fails, guards, and a DMP on a Route."""

import gymnasium as gym
import numpy as np
import pytest

from skillweave.core.skill import SkillStatus
from skillweave.core.validation import InvalidInputError
from skillweave.skills.dmp import DMPConfig, DMPModel, DMPSkill, Route
from skillweave.skills.plan import Guard, PlanningFailure, PlanPlayingSkill, Stop, join_segments

BOX2 = gym.spaces.Box(-np.inf, np.inf, (2,), np.float64)
BOX3 = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)


def _line(start: np.ndarray, state: dict) -> np.ndarray:
    """Three waypoints from ``start`` to the state's goal, start excluded."""
    return start + np.linspace(0, 1, 4)[1:, None] * (state["goal"] - start)


def _skill(**parts) -> PlanPlayingSkill:
    return PlanPlayingSkill("line", BOX2, BOX2, "x", None, None, None, None, planner=_line, **parts)


def _play(skill, state: dict, ticks: int) -> list[np.ndarray]:
    skill.on_selected(state, np.random.default_rng(0))
    return [skill.step(state) for _ in range(ticks)]


def test_join_segments_holds_each_command_along_its_waypoints():
    plan = join_segments([(np.zeros((2, 2)), -1.0), (np.ones((1, 2)), 1.0)])
    np.testing.assert_array_equal(plan, [[0, 0, -1], [0, 0, -1], [1, 1, 1]])
    assert join_segments([(np.zeros((1, 1)), np.array([2.0, 3.0]))]).tolist() == [[0, 2, 3]]
    with pytest.raises(InvalidInputError):
        join_segments([])


def test_planner_is_played_then_terminates():
    sk = _skill()
    state = {"x": np.zeros(2), "goal": np.array([3.0, 0.0])}
    acts = _play(sk, state, 3)
    np.testing.assert_allclose(acts, [[1, 0], [2, 0], [3, 0]])
    assert sk.played == 3 and sk.termination(state) == 1.0
    with pytest.raises(InvalidInputError, match="needs a planner"):
        PlanPlayingSkill("none", BOX2, BOX2, "x", None, None, None, None)


def _unreachable(start, state):
    raise PlanningFailure("no path")


def test_planning_failure_holds_with_a_hold_part_and_raises_without():
    state = {"x": np.array([1.0, 2.0])}
    held = PlanPlayingSkill("p", BOX2, BOX2, "x", None, None, None, None, planner=_unreachable,
                            hold=lambda s: s["x"] * 10)
    acts = _play(held, state, 1)
    assert held.result().status is SkillStatus.FAILURE and held.result().message == "planning failed: no path"
    np.testing.assert_array_equal(acts[0], [10.0, 20.0])
    bare = PlanPlayingSkill("p", BOX2, BOX2, "x", None, None, None, None, planner=_unreachable)
    with pytest.raises(PlanningFailure):
        bare.on_selected(state, np.random.default_rng(0))


class _StopAfter(Guard):
    """Stops once ``n`` waypoints are played; counts its resets."""

    def __init__(self, n: int) -> None:
        self.n, self.resets = n, 0

    def reset(self, skill, shared_state) -> None:
        self.resets += 1

    def __call__(self, skill, shared_state):
        return Stop(np.full(2, -9.0), f"stopped after {skill.played}") if skill.played >= self.n else None


def test_guard_stops_the_activation_with_its_own_action():
    g = _StopAfter(2)
    sk = _skill(guards=[g])
    state = {"x": np.zeros(2), "goal": np.array([3.0, 3.0])}
    acts = _play(sk, state, 3)
    np.testing.assert_allclose(acts[:2], [[1, 1], [2, 2]])
    np.testing.assert_array_equal(acts[2], [-9.0, -9.0])
    r = sk.result()
    assert (r.status, r.message, r.steps) == (SkillStatus.FAILURE, "stopped after 2", 2)
    _play(sk, state, 1)  # a new activation resets the guard and the plan
    assert g.resets == 2 and sk.result().status is SkillStatus.RUNNING


@pytest.fixture(scope="module")
def dmp() -> DMPModel:
    t = np.linspace(0, 1, 21)[:, None]
    return DMPModel(2, DMPConfig(execution_time=1.0, dt=0.1)).fit([np.hstack([t, t**2])])


def test_dmp_route_adds_command_columns_and_a_tail(dmp):
    tail = np.array([[1.0, 1.0, 5.0], [1.0, 1.0, 5.0]])
    route = lambda s: Route(goal=s["goal"], command=-1.0, then=tail)  # noqa: E731
    sk = DMPSkill("reach", dmp, state_key="x", route=route, action_space=BOX3)
    state = {"x": np.zeros(2), "goal": np.array([1.0, 1.0])}
    sk.on_selected(state, np.random.default_rng(0))
    motion = dmp.rollout(np.zeros(2), state["goal"])[1:]
    np.testing.assert_array_equal(sk.plan, np.vstack([np.column_stack([motion, np.full(len(motion), -1.0)]), tail]))
    np.testing.assert_allclose(motion[-1], state["goal"], atol=0.05)
    plain = DMPSkill("reach", dmp, goal=state["goal"], state_key="x")
    plain.on_selected(state, np.random.default_rng(0))
    np.testing.assert_array_equal(plain.plan, motion)
    with pytest.raises(InvalidInputError, match="route"):
        DMPSkill("both", dmp, goal=np.ones(2), route=route)
