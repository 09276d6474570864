import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import skillweave.envs  # noqa: F401  (registers the ids)
from skillweave.tasks.stage import IMAGE_KEY, NOMINAL_SLOT, STATE_KEY, StageTaskConfig, StageTaskEnv, demonstrate


def test_passes_gymnasium_checker_and_is_registered():
    check_env(StageTaskEnv(), skip_render_check=False)
    env = gym.make("skillweave/StageTask-v0", image_size=24)
    obs, _ = env.reset(seed=0)
    assert obs[IMAGE_KEY].shape == (24, 24, 3) and obs[STATE_KEY].shape == (5,)


def test_demonstrations_succeed_with_different_lengths():
    env = StageTaskEnv()
    rng = np.random.default_rng(0)
    eps = [demonstrate(env, rng, seed=i) for i in range(6)]
    assert all(e.metadata["success"] for e in eps)
    lengths = [len(e) for e in eps]
    assert len(set(lengths)) > 3  # not time-aligned
    stages = eps[0]["stage"]
    assert list(np.unique(stages)) == [0, 1, 2] and np.all(np.diff(stages) >= 0)


def test_grasp_carry_and_nominal_slot_is_not_enough():
    env = StageTaskEnv(StageTaskConfig())
    env.reset(seed=3)
    s = env.get_state()
    state = {**s, "gripper": s["block"], "held": False}
    env.reset(options={"state": state})
    obs, *_ = env.step(np.array([0, 0, 1.0]))
    assert obs[STATE_KEY][4] == 1.0
    # carrying the block to the nominal slot succeeds only when the random offset is within tolerance
    hits = 0
    for seed in range(40):
        env.reset(seed=seed)
        st = {**env.get_state(), "gripper": list(NOMINAL_SLOT), "block": list(NOMINAL_SLOT), "held": True}
        env.reset(options={"state": st})
        _, _, _term, _, info = env.step(np.array([0, 0, 1.0]))
        hits += info["success"]
    assert hits / 40 < 0.5


def test_render_is_fast():
    import time

    env = StageTaskEnv(StageTaskConfig(image_size=64))
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(100):
        env.step(env.action_space.sample())
    assert (time.perf_counter() - t) / 100 < 0.005
