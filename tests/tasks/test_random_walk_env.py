import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import skillweave.envs  # noqa: F401  (registration)
from skillweave.tasks.random_walk.env import RandomWalkEnv
from skillweave.tasks.random_walk.library import RandomWalkDynamics


def test_env_checker_and_registration():
    check_env(RandomWalkEnv(19), skip_render_check=True)
    env = gym.make("skillweave/RandomWalk-v0", n_states=5)
    obs, _ = env.reset(seed=0)
    assert obs == 1


def test_walk_dynamics_and_wall():
    env = RandomWalkEnv(3)
    env.reset(seed=0)
    assert env.step(0)[0] == 1  # wall at the left
    for _ in range(2):
        env.step(1)
    s, r, term, _, info = env.step(1)
    assert (s, r, term, info["success"]) == (4, 1.0, True, True)


def test_oracle_dynamics_respect_termination_and_noise():
    rng = np.random.default_rng(0)
    d = RandomWalkDynamics("right", 0.9, 100)
    final = d.sample(np.array([[1.0]]), 10, 4000, rng)[0, :, -1, 0]
    # Expected progress for β = 0.9 over 10 steps: sum_{k=0}^{9} 0.9^k ≈ 6.51 states.
    assert abs((final - 1).mean() - sum(0.9**k for k in range(10))) < 0.1
    noisy = RandomWalkDynamics("left", 0.5, 100, noise=0.5).sample(np.array([[50.0]]), 10, 4000, rng)
    wrong = (noisy[0, :, -1, 0] > 50).mean()  # a left skill never goes right unless the model lies
    assert 0.2 < wrong < 0.3  # half the predictions are uniform on [1, 101], about half of those > 50
