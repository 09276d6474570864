import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import skillweave.envs  # noqa: F401  (registers the ids)
from skillweave.core.episode import STATE
from skillweave.core.validation import InvalidInputError
from skillweave.skills.plan import join_segments
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import GearKinematics, GearSkillConfig, plan_subtask


@pytest.fixture(scope="module")
def env():
    e = GearAssemblyEnv(GearAssemblyConfig(render=False))
    yield e
    e.close()


def test_registered_env_passes_the_gymnasium_checker():
    e = gym.make("skillweave/GearAssembly-v0", image_size=32)
    check_env(e.unwrapped, skip_render_check=True)
    obs, _ = e.reset(seed=0)
    assert obs["observation.images.head"].shape == (32, 32, 3)
    assert obs["observation.images.wrist"].dtype == np.uint8
    assert obs["observation.images.wrist"].std() > 5  # a real rendered scene, not a blank frame
    e.close()


def test_reset_is_seeded_and_randomises_the_peg(env):
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=3)
    c, _ = env.reset(seed=4)
    np.testing.assert_array_equal(a[STATE], b[STATE])
    np.testing.assert_array_equal(a["peg_pose"], b["peg_pose"])
    assert np.abs(a["peg_pose"][:2] - c["peg_pose"][:2]).max() > 1e-3


def test_bad_action_and_config_raise_clear_errors(env):
    env.reset(seed=0)
    with pytest.raises(InvalidInputError, match="8 finite numbers"):
        env.step(np.full(8, np.nan))
    with pytest.raises(InvalidInputError, match="unknown camera"):
        GearAssemblyEnv(GearAssemblyConfig(cameras=("left",)))


def test_snapshot_restore_roundtrip(env):
    env.reset(seed=1)
    snap = env.snapshot()
    q0 = env.q
    env.step(np.concatenate([q0 + 0.05, [1.0]]))
    assert np.abs(env.q - q0).max() > 1e-3
    env.restore(snap)
    np.testing.assert_allclose(env.q, q0)


def test_grasp_offset_comes_from_contact_not_a_constant(env):
    """The funnel grasp centres the hub along the closing axis (y) and keeps the placement error along x."""
    kin, cfg = GearKinematics(), GearSkillConfig()
    offsets = []
    for gx in (-0.012, 0.010):
        obs, _ = env.reset(seed=0, options={"gear_xy": [-0.02 + gx, -0.16 + 0.008]})
        for a in join_segments(plan_subtask(kin, "pick", obs, cfg, use_planner=False)):
            obs, *_ = env.step(a)
        assert env.gear_in_hand()
        offsets.append(env.grasp_offset())
    offsets = np.array(offsets)
    assert abs(offsets[1, 0] - offsets[0, 0]) > 0.012  # kept along the pad axis
    assert np.abs(offsets[:, 1]).max() < 0.004  # pushed to the centre along the closing axis
