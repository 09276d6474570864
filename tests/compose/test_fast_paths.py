"""The composer's fast paths answer exactly what the general checks answer."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose.composer import _end_stats, _is_batchable
from skillweave.core.interfaces import BatchableDynamics
from skillweave.core.skill import _as_space_sample, _has_non_finite, _in_space
from skillweave.tasks.random_walk.library import RandomWalkDynamics


class _Batched:
    batch_key = "k"

    def sample(self, states, n_steps, n_samples, rng):
        return np.zeros((len(states), n_samples, n_steps, 1))

    @classmethod
    def sample_many(cls, models, states, n_steps, n_samples, rng):
        return np.zeros((len(models), len(states), n_samples, n_steps, 1))


class _Blocked(_Batched):
    def __init__(self) -> None:
        self.sample_many = None  # a method blocked by None is not part of the protocol


class _InitAttr:
    def __init__(self) -> None:
        self.batch_key = 1
        self.sample = lambda *a: None
        self.sample_many = lambda *a: None


class _Registered:
    pass


BatchableDynamics.register(_Registered)


@pytest.mark.parametrize("dyn", [_Batched(), _Blocked(), _InitAttr(), _Registered(), object(),
                                 RandomWalkDynamics("right", 0.5, 5)])
def test_is_batchable_is_isinstance(dyn) -> None:
    assert _is_batchable(dyn) == isinstance(dyn, BatchableDynamics)


SPACES = [gym.spaces.Discrete(5), gym.spaces.Discrete(3, start=2), gym.spaces.Discrete(4, dtype=np.int32),
          gym.spaces.Box(-1.0, 1.0, (2,), np.float32), gym.spaces.Box(-np.inf, np.inf, (3,), np.float64),
          gym.spaces.Box(0, 255, (2, 2), np.uint8), gym.spaces.MultiBinary(2)]
VALUES = [0, 1, 2, 4, 5, -1, 2**63, -(2**63) - 1, True, 1.0, 1.5, np.int64(3), np.int32(3), np.float64(2.0),
          np.array(2), np.array([0.5, -0.5]), np.array([0.5, 2.0]), np.array([np.nan, 0.0]), [0.1, 0.2],
          np.array([1.0, 2.0, np.inf]), np.zeros((2, 2)), np.full((2, 2), 300.0), np.array([1, 0]), "a", None]


@pytest.mark.parametrize("space", SPACES, ids=str)
def test_in_space_is_contains(space) -> None:
    for x in VALUES:
        try:
            want: object = bool(space.contains(_as_space_sample(x, space)))
        except Exception as e:
            want = type(e)
        try:
            got: object = _in_space(x, space)
        except Exception as e:
            got = type(e)
        assert got == want, (space, x)


def test_has_non_finite_fast_path() -> None:
    for x in [0, 1, -5, 2**63 - 1, 2**63, 1.0, float("nan"), float("inf"), -float("inf"), np.float64(np.nan),
              np.array([1.0, np.inf]), [1.0, 2.0], "x", True]:
        tx = type(x)
        if tx in (int, float):
            try:
                want: object = not bool(np.isfinite(np.asarray(x, dtype=float)).all())
            except Exception as e:
                want = type(e)
            try:
                got: object = _has_non_finite(x)
            except Exception as e:
                got = type(e)
            assert got == want, x


def test_end_stats_match_numpy() -> None:
    rng = np.random.default_rng(0)
    for s in (1, 4):
        pred = {"a": rng.normal(size=(s, 10, 3)), "b": rng.normal(size=(s, 10, 3)) * 1e6,
                "f32": rng.normal(size=(s, 10, 3)).astype(np.float32), "int": rng.integers(0, 9, (s, 10, 3))}
        mean, std = _end_stats(pred)
        for n, p in pred.items():
            want_mean, want_std = p[:, -1, :].mean(axis=0).tolist(), p[:, -1, :].std(axis=0).tolist()
            assert mean[n] == want_mean and std[n] == want_std
            assert [type(v) for v in mean[n] + std[n]] == [type(v) for v in want_mean + want_std]


def test_smdp_greedy_matches_numpy_rule() -> None:
    from skillweave.compose.baselines import SMDPQLearner
    from skillweave.tasks.random_walk.library import make_thesis_skills

    learner = SMDPQLearner(6, make_thesis_skills(4))
    table = np.random.default_rng(0).integers(-3, 1, size=(6, 5)).astype(float)  # many ties
    table[2] += 1e-13  # ties within the 1e-12 tolerance
    learner.q = table
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    for k in range(500):
        s = k % 6
        row = table[s]
        want = int(b.choice(np.flatnonzero(row >= row.max() - 1e-12)))
        assert learner._greedy(s, a) == want
    assert a.random() == b.random()
