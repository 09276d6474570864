"""The random walk's one-state fast path predicts exactly what the array loop predicts, draw for draw."""

from __future__ import annotations

import numpy as np
import pytest

from skillweave.tasks.random_walk.library import RandomWalkDynamics


def _array_loop(dyn: RandomWalkDynamics, states, n_steps, n_samples, rng):
    """The original (array) implementation of RandomWalkDynamics.sample, kept as the reference."""
    states = np.asarray(states, dtype=np.float64)
    B = states.shape[0]
    pos = np.repeat(states[:, None, 0], n_samples, axis=1)
    alive = np.ones((B, n_samples), dtype=bool)
    goal = dyn.n_states + 1
    out = np.empty((B, n_samples, n_steps, 1))
    for t in range(n_steps):
        if dyn.direction == "right":
            move = np.ones_like(pos)
        elif dyn.direction == "left":
            move = -np.ones_like(pos)
        else:
            move = rng.choice([-1.0, 1.0], size=pos.shape)
        moving = alive & (pos < goal)
        pos = np.where(moving, np.clip(pos + move, 1, goal), pos)
        out[:, :, t, 0] = pos
        alive &= rng.random(pos.shape) < dyn.continue_prob
    if dyn.noise > 0:
        wrong = rng.random((B, n_samples)) < dyn.noise
        fake = rng.integers(1, goal + 1, size=(B, n_samples)).astype(np.float64)
        out[:, :, -1, 0] = np.where(wrong, fake, out[:, :, -1, 0])
    return out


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


def test_batched_states_still_use_the_array_loop() -> None:
    dyn = RandomWalkDynamics("random", 0.5, n_states=19, noise=0.2)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    np.testing.assert_array_equal(dyn.sample(np.array([[1.0], [4.0]]), 10, 16, a),
                                  _array_loop(dyn, np.array([[1.0], [4.0]]), 10, 16, b))
