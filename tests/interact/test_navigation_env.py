import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import skillweave.envs  # noqa: F401  (registers the ids)
from skillweave.core.validation import InvalidInputError
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask, default_targets
from skillweave.interact.demonstrators import EIGHT_DIRECTIONS, ExpertDemonstrator, KeyboardDemonstrator, SimulatedKeys


def test_targets_are_where_cos_equals_sin():
    t = default_targets()
    assert t.shape == (4, 2)
    np.testing.assert_allclose(np.cos(t[:, 0]), np.sin(t[:, 0]), atol=1e-12)
    np.testing.assert_allclose(t[:, 1], np.sin(t[:, 0]))
    assert t[-1, 0] < 4 * np.pi


def test_check_env_and_registration():
    env = gym.make("skillweave/Navigation2D-v0")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    assert obs[0] == 0.0 and -np.pi / 2 <= obs[1] <= np.pi / 2 and obs[2] == 0


@pytest.mark.parametrize("kind", ["expert", "keyboard"])
def test_demonstrators_visit_all_targets_in_order(kind):
    task = NavigationTask()
    env = Navigation2DEnv(task)
    demo = ExpertDemonstrator(task.targets) if kind == "expert" else KeyboardDemonstrator(SimulatedKeys(task.targets))
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    visits = []
    for _ in range(400):
        a = demo.act(obs, rng)
        assert np.linalg.norm(a) == pytest.approx(0.1)
        if kind == "keyboard":
            assert np.min(np.linalg.norm(EIGHT_DIRECTIONS * 0.1 - a, axis=1)) < 1e-12
        obs, r, term, trunc, info = env.step(a)
        if r > 0:
            visits.append(int(obs[2]))
        if term or trunc:
            break
    assert info["success"] and visits == [1, 2, 3, 4]


def test_reset_options_and_errors():
    env = Navigation2DEnv()
    obs, _ = env.reset(options={"start": (1.0, 0.5), "n_visited": 2})
    assert obs.tolist() == [1.0, 0.5, 2.0]
    with pytest.raises(InvalidInputError):
        env.reset(options={"n_visited": 7})
    with pytest.raises(InvalidInputError):
        env.step(np.array([np.nan, 0.0]))
