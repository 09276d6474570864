"""The inspection task's episode wrappers: one assembly, the hold over the last part, filming one episode."""

import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.tasks.inspection import (
    N_PARTS,
    FilmEpisodes,
    FixedAssembly,
    HoldAtLastPart,
    InspectionConfig,
    InspectionEnv,
    InspectionExpert,
    next_inspection_point,
)

LAYOUT = np.array([[-0.2, -0.15], [-0.15, 0.15], [0.05, 0.15], [0.05, -0.12]])


def _episode(env, seed):
    obs, _ = env.reset(seed=seed)
    rng, expert, steps = np.random.default_rng(seed), InspectionExpert(), []
    while True:
        obs, reward, term, trunc, info = env.step(expert.act(obs, rng))
        steps.append((obs, reward, term, trunc, info))
        if term or trunc:
            return steps


@pytest.mark.parametrize("moving", [False, True])
def test_the_expert_holds_over_the_last_part_for_the_hold_steps(moving):
    base = InspectionEnv(InspectionConfig(moving=moving, render=False))
    plain = _episode(FixedAssembly(base, LAYOUT), 0)
    held = _episode(HoldAtLastPart(FixedAssembly(base, LAYOUT), 5), 0)
    # the same episode up to the last inspection, then 5 more steps over the last part
    assert len(held) == len(plain) + 5 and plain[-1][2] and held[-1][2]
    np.testing.assert_allclose(held[len(plain) - 1][0]["eef_pos"], plain[-1][0]["eef_pos"])
    assert [s[1] for s in held] == [0.0] * (len(held) - 1) + [1.0]
    for obs, _, _, trunc, info in held[len(plain) - 1 :]:
        assert obs["n_visited"][0] == N_PARTS and info["success"] and not trunc
        assert np.linalg.norm(next_inspection_point(obs, 0.14) - obs["eef_pos"]) < base.config.visit_radius
    assert not any(s[2] for s in held[:-1])
    if not moving:  # every reset has the fixed assembly
        np.testing.assert_array_equal(held[0][0]["parts"][:, :2], LAYOUT)


def test_hold_snapshot_restore_and_bad_steps():
    env = HoldAtLastPart(InspectionEnv(InspectionConfig(render=False)), 3)
    env.held = 1
    snap = env.snapshot()
    env.held = -1
    env.restore(snap)
    assert env.held == 1
    with pytest.raises(InvalidInputError, match="steps"):
        HoldAtLastPart(env, -1)


def test_film_records_only_the_chosen_episode_wrist_beside_overview():
    env = FilmEpisodes(InspectionEnv(max_steps=6), episode=1, size=32)
    for _ in range(3):  # episode 0: not filmed; 1: filmed; 2: a later reset keeps episode 1's frames
        env.reset(seed=0)
        for _ in range(4):
            env.step(np.array([0.02, 0.0, 0.0]))
        if env.n_resets == 1:
            assert len(env.frames) == 0
        if env.n_resets == 2:
            frames = env.frames
    assert frames.shape == (5, 32, 64, 3) and frames.dtype == np.uint8
    assert len(env.frames) == 5
    # the overview half shows the arm (it moves), the wrist half the table scrolling under the camera
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).sum() > 0
