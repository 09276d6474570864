"""KeyDoor: environment dynamics and cloning, every skill's initiation set and termination, the demonstrator."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose import run_activation
from skillweave.core.results import wilson_interval
from skillweave.core.skill import SkillStatus
from skillweave.tasks.keydoor import ENV_ID, SKILL_NAMES, KeyDoorEnv, demonstrations, make_library, shortest_path
from skillweave.tasks.keydoor.env import (
    DOOR_OPEN_DIM,
    DROP,
    HELD,
    OPEN_DOOR,
    PICK,
    ROOM,
    STATE_DIM,
    STATE_KEY,
    move_towards,
)


def _walk(env: KeyDoorEnv, goal, check_door: bool = False):
    """Walk the shortest path to ``goal``; returns the last step's (obs, reward, terminated, truncated, info)."""
    out = (env._obs(), 0.0, False, False, {})
    path = shortest_path(env.blocked(), env.agent, goal)
    assert path is not None
    for i in range(len(path) - 1):
        out = env.step(move_towards(path[i:]))
        if check_door and path[i + 1] == env.door:
            assert out[0][STATE_KEY][ROOM] == 1  # the doorway has its own room code
    return out


def test_registered_and_layouts_differ_per_seed():
    env = gym.make(ENV_ID)
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    c, _ = env.reset(seed=1)
    assert a[STATE_KEY].shape == (STATE_DIM,) and env.observation_space.contains(a)
    assert not np.array_equal(a[STATE_KEY], b[STATE_KEY])
    np.testing.assert_array_equal(a[STATE_KEY], c[STATE_KEY])


def test_key_door_goal_dynamics():
    env = KeyDoorEnv()
    obs, _ = env.reset(seed=3)
    s = obs[STATE_KEY]
    assert s[HELD] == 0 and s[DOOR_OPEN_DIM] == 0 and s[ROOM] == 0
    before = env.agent
    obs, *_ = env.step(OPEN_DOOR)  # no key, not at the door: nothing happens
    assert env.agent == before and not env.door_open
    obs, *_ = env.step(PICK)  # not on the key
    assert obs[STATE_KEY][HELD] == 0
    assert shortest_path(env.blocked(), env.agent, env.goal) is None  # the closed door separates the rooms
    obs = _walk(env, env.key)[0]
    assert env.agent == env.key
    obs, *_ = env.step(PICK)
    assert obs[STATE_KEY][HELD] == 1
    np.testing.assert_allclose(obs[STATE_KEY][2:4], obs[STATE_KEY][0:2])  # the key moves with the agent
    obs = _walk(env, env.approach_cell())[0]
    obs, _, term, _, info = env.step(OPEN_DOOR)
    s = obs[STATE_KEY]
    assert s[DOOR_OPEN_DIM] == 1 and s[HELD] == 0 and not term and not info["success"]
    np.testing.assert_allclose(s[2:4], s[4:6])  # the key stays in the lock
    obs, *_ = env.step(DROP)  # nothing to drop any more
    assert obs[STATE_KEY][HELD] == 0
    assert env.door in shortest_path(env.blocked(), env.agent, env.goal)
    obs, r, term, _, info = _walk(env, env.goal, check_door=True)
    assert term and info["success"] and r == 1.0 and obs[STATE_KEY][ROOM] == 2
    with pytest.raises(ValueError, match="action"):
        env.step(9)


def test_deepcopy_is_an_independent_clone():
    env = KeyDoorEnv()
    env.reset(seed=5)
    clone = copy.deepcopy(env)
    _walk(clone, clone.key)
    clone.step(PICK)
    assert clone.held and not env.held and env.agent != clone.agent
    # same future from the same state: the clone's random stream is a copy too
    twin = copy.deepcopy(env)
    a, _ = env.reset()
    b, _ = twin.reset()
    np.testing.assert_array_equal(a[STATE_KEY], b[STATE_KEY])


def _skills(env):
    return {s.name: s for s in make_library(env)}


def test_initiation_sets_follow_the_flags():
    env = KeyDoorEnv()
    obs, _ = env.reset(seed=7)
    sk = _skills(env)
    start = {n: sk[n].can_start(obs) for n in SKILL_NAMES}
    assert start == {"go_to_key": True, "pick_key": False, "go_to_door": env.agent != env.approach_cell(),
                     "open_door": False, "go_to_goal": False, "go_to_corner": True, "drop_key": False}
    obs = _walk(env, env.key)[0]
    assert sk["pick_key"].can_start(obs) and not sk["go_to_key"].can_start(obs)
    obs, *_ = env.step(PICK)
    assert sk["drop_key"].can_start(obs) and not sk["pick_key"].can_start(obs) and not sk["open_door"].can_start(obs)
    obs = _walk(env, env.approach_cell())[0]
    assert sk["open_door"].can_start(obs) and not sk["go_to_door"].can_start(obs)
    obs, *_ = env.step(OPEN_DOOR)
    assert sk["go_to_goal"].can_start(obs)
    assert not any(sk[n].can_start(obs) for n in ("go_to_key", "pick_key", "go_to_door", "open_door", "drop_key"))


@pytest.mark.parametrize("seed", [0, 11])
def test_each_skill_terminates_where_it_should(seed):
    env = KeyDoorEnv()
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    sk = _skills(env)

    def run(name):
        assert sk[name].can_start(obs), name
        out = run_activation(sk[name], env, obs, rng, 100)
        assert sk[name].result().status is SkillStatus.SUCCESS, (name, sk[name].result())
        return out[0]

    obs = run("go_to_corner")
    assert env.agent in env.room_corners(0)
    obs = run("go_to_key")
    assert env.agent == env.key
    obs = run("pick_key")
    assert env.held and sk["pick_key"].result().steps == 1
    obs = run("drop_key")  # regressive: the flag flips back
    assert not env.held and env.key == env.agent
    obs = run("pick_key")
    if sk["go_to_door"].can_start(obs):
        obs = run("go_to_door")
    assert env.agent == env.approach_cell()
    obs = run("open_door")
    assert env.door_open
    obs = run("go_to_goal")
    assert env.agent == env.goal


def test_corner_distractor_draws_its_corner_from_the_activation_rng():
    env = KeyDoorEnv()
    obs, _ = env.reset(seed=2)
    corner = _skills(env)["go_to_corner"]
    ends = set()
    for k in range(12):
        clone = copy.deepcopy(env)
        run_activation(corner, clone, obs, np.random.default_rng(k), 100)
        ends.add(clone.agent)
    assert len(ends) >= 3 and ends <= set(env.room_corners(0))


def test_skill_needs_a_keydoor_env():
    with pytest.raises(TypeError, match="KeyDoorEnv"):
        make_library(gym.make("CartPole-v1"))


def test_demonstrator_reaches_the_goal():
    demos = demonstrations(list(range(20)), np.random.default_rng(0))
    for d in demos:
        s = d[STATE_KEY]
        assert d.metadata["success"] and s[-1][DOOR_OPEN_DIM] == 1 and s[-1][ROOM] == 2
        assert d.metadata["skills"][-2:] == ["open_door", "go_to_goal"]
        assert np.all(np.diff(d["skill"]) >= 0)  # skills run in the task order
        assert len(d) == len(d["skill"])
    assert len({len(d) for d in demos}) > 3  # detours and layouts make the lengths differ


def test_wilson_interval():
    lo, hi = wilson_interval(49, 50)
    assert 0.89 < lo < 0.9 and hi > 0.99
    assert np.isnan(wilson_interval(0, 0)).all()  # no trials: no interval


def test_progress_features_are_distances_and_flags():
    from skillweave.tasks.keydoor.encoder import STATE_SPEC, make_encoder, progress_features

    env = KeyDoorEnv()
    obs, _ = env.reset(seed=4)
    s = make_encoder().encode(obs)
    assert STATE_SPEC.dim == len(s) and STATE_SPEC.continuous == tuple(range(8))
    f = progress_features(s[None])[0]
    norm = env.config.width + env.config.height - 2
    manhattan = [abs(c[0] - env.agent[0]) + abs(c[1] - env.agent[1]) for c in (env.key, env.door, env.goal)]
    np.testing.assert_allclose(f[:3], np.array(manhattan) / norm, atol=1e-6)
    np.testing.assert_array_equal(f[3:], [0, 0, 0])
    _walk(env, env.key)
    obs, *_ = env.step(PICK)
    held = progress_features(make_encoder().encode(obs)[None])[0]
    noisy = make_encoder().encode(obs).copy()
    noisy[2:4] += 0.3  # a model's noise on the held key's position does not move the features
    np.testing.assert_allclose(progress_features(noisy[None])[0], held)
    assert held[0] == 0 and held[3] == 1
    with pytest.raises(ValueError, match="shape"):
        progress_features(s)
