"""Renderers are kept per image size: a 128-px render() between steps changes no observation."""

from __future__ import annotations

import numpy as np

from skillweave.core.episode import image_key
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv


def test_render_between_steps_reuses_contexts_and_changes_nothing() -> None:
    a = GearAssemblyEnv(GearAssemblyConfig(image_size=32))
    b = GearAssemblyEnv(GearAssemblyConfig(image_size=32))
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    first = dict(a._renderers)
    action = np.concatenate([oa["observation.state"][:7], [1.0]])
    for _ in range(3):
        frame = b.render()
        assert frame.shape == (128, 128, 3)
        oa, *_ = a.step(action)
        ob, *_ = b.step(action)
        for c in a.config.cameras:
            np.testing.assert_array_equal(oa[image_key(c)], ob[image_key(c)])
    assert a._renderers == first and set(b._renderers) == {32, 128}
    assert b.render() is not b.render()  # a fresh array per call
    a.close()
    b.close()
    assert not b._renderers
