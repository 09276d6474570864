"""The random walk's one-state fast path predicts exactly what the array loop predicts, draw for draw."""

from __future__ import annotations

import numpy as np
import pytest

from skillweave.tasks.random_walk.library import RandomWalkDynamics


def _array_loop(dyn: RandomWalkDynamics, states, n_steps, n_samples, rng):
    """The array implementation of RandomWalkDynamics.sample, the reference: a second, unused state column
    keeps a single state off the fast path (which takes exactly one (1, 1) state), so the same call runs the
    batched loop on column 0."""
    states = np.asarray(states, dtype=np.float64)
    return dyn.sample(np.column_stack([states[:, 0], np.zeros(len(states))]), n_steps, n_samples, rng)


@pytest.mark.parametrize("direction", ["right", "left", "random"])
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_fast_path_matches_array_loop(direction: str, noise: float) -> None:
    for cp in (0.2, 0.5, 0.9, 1.0):
        dyn = RandomWalkDynamics(direction, cp, n_states=19, noise=noise)
        for seed in range(40):
            for start in (1.0, 5.0, 19.0, 20.0, 0.0, 7.5):
                for n_steps in (1, 3, 10):
                    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
                    a.random(seed % 3)  # leave the generators mid-stream (PCG64 keeps a half-used word)
                    b.random(seed % 3)
                    a.integers(0, 2)
                    b.integers(0, 2)
                    got = dyn.sample(np.array([[start]]), n_steps, 1, a)
                    want = _array_loop(dyn, np.array([[start]]), n_steps, 1, b)
                    assert got.shape == want.shape and got.dtype == want.dtype
                    np.testing.assert_array_equal(got, want)
                    assert a.random() == b.random() and a.integers(0, 2) == b.integers(0, 2)  # same stream after


def test_batched_states_walk_from_their_own_starts() -> None:
    """The array loop itself: every sample moves ±1 a step while alive, stays in [1, goal], freezes at the goal."""
    dyn = RandomWalkDynamics("random", 0.9, n_states=19)
    out = dyn.sample(np.array([[1.0], [19.0]]), 10, 16, np.random.default_rng(3))
    assert out.shape == (2, 16, 10, 1) and out.min() >= 1 and out.max() <= 20
    steps = np.diff(np.concatenate([np.broadcast_to(np.array([1.0, 19.0])[:, None, None, None], (2, 16, 1, 1)), out],
                                   axis=2), axis=2)
    assert set(np.unique(steps)) <= {-1.0, 0.0, 1.0}
    at_goal = out[1, :, :-1, 0] == 20
    assert (out[1, :, 1:, 0][at_goal] == 20).all()  # the goal absorbs
    right = RandomWalkDynamics("right", 1.0, n_states=19).sample(np.array([[3.0], [18.0]]), 4, 2,
                                                                np.random.default_rng(0))
    np.testing.assert_array_equal(right[:, 0, :, 0], [[4, 5, 6, 7], [19, 20, 20, 20]])
