"""The random walk's env and step model name their bad inputs; the text render shows agent and goal."""

from __future__ import annotations

import pytest

from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import RandomWalkDynamics


def test_bad_sizes_starts_and_actions_are_named():
    with pytest.raises(ValueError, match="n_states must be >= 1"):
        RandomWalkEnv(0)
    env = RandomWalkEnv(5)
    with pytest.raises(ValueError, match=r"start must be a non-terminal state in \[1, 5\], got 6"):
        env.reset(seed=0, options={"start": 6})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions are 0 \(left\) or 1 \(right\), got 2"):
        env.step(2)
    with pytest.raises(ValueError, match="continue_prob and noise must lie in"):
        RandomWalkDynamics("right", 1.5, n_states=5)


def test_render_draws_the_agent_and_the_goal():
    env = RandomWalkEnv(5)
    env.reset(seed=0, options={"start": 4})
    assert env.goal == 6 and env.render() == "....@.G"
    state, reward, terminated, _, info = env.step(1)
    state, reward, terminated, _, info = env.step(1)
    assert state == env.goal and reward == 1.0 and terminated and info["success"]
    assert env.render() == "......G"  # the agent stands on the goal
