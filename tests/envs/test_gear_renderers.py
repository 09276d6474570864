"""Observation frames come from one camera rig that culls what each camera cannot see: they are the frames
a plain ``mujoco.Renderer`` draws, pixel for pixel, in any pose; a 128-px render() between steps changes
no observation."""

from __future__ import annotations

import copy

import numpy as np

from skillweave.core.episode import image_key
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv


def test_rig_frames_equal_plain_renders_in_random_poses() -> None:
    env = GearAssemblyEnv(GearAssemblyConfig(image_size=64))
    obs, _ = env.reset(seed=1)
    rng = np.random.default_rng(0)
    culled = 0
    for i in range(16):
        # wide jumps every few steps put the arm (and the wrist camera) all over the workspace
        q = rng.uniform(env.joint_low, env.joint_high) * 0.6 if i % 4 == 0 else obs["observation.state"][:7]
        q = np.clip(q + rng.normal(0, 0.2, 7), env.joint_low, env.joint_high)
        obs, *_ = env.step(np.r_[q, rng.choice([-1.0, 1.0])])
        for k, c in enumerate(env.config.cameras):
            np.testing.assert_array_equal(obs[image_key(c)], env.render_camera(c), err_msg=f"step {i} {c}")
            culled += int(env._rig._outside(env.data, k).sum())
    assert culled > 0  # the comparison covered culled scenes
    twin = copy.deepcopy(env)  # its own GL contexts, the same state and frames
    here, there = env.restore(env.snapshot()), twin._obs()
    for c in env.config.cameras:
        np.testing.assert_array_equal(there[image_key(c)], here[image_key(c)])
    twin.close()
    env.close()
    assert env._rig is None and not env._renderers


def test_render_between_steps_changes_nothing() -> None:
    a = GearAssemblyEnv(GearAssemblyConfig(image_size=32))
    b = GearAssemblyEnv(GearAssemblyConfig(image_size=32))
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    rig = a._rig
    action = np.concatenate([oa["observation.state"][:7], [1.0]])
    for _ in range(3):
        frame = b.render()
        assert frame.shape == (128, 128, 3)
        oa, *_ = a.step(action)
        ob, *_ = b.step(action)
        for c in a.config.cameras:
            np.testing.assert_array_equal(oa[image_key(c)], ob[image_key(c)])
    assert a._rig is rig and not a._renderers and set(b._renderers) == {128}
    assert b.render() is not b.render()  # a fresh array per call
    a.close()
    b.close()
    assert not b._renderers
