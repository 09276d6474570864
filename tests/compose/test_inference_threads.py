"""The composer decides with one BLAS thread (not only one torch thread), restores the caller's count, and
decides the same whatever count the process runs BLAS with."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.composer import _threads_differ, inference_threads
from skillweave.core import IdentityEncoder, Skill
from skillweave.core.interfaces import StateSpec
from skillweave.core.process import blas_libraries
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig

D = 8

pytestmark = pytest.mark.skipif(not blas_libraries(), reason="threadpoolctl finds no BLAS library here")


class _ModelSkill(Skill):
    def __init__(self, name: str, dynamics: MLPOutcomeModel) -> None:
        box = gym.spaces.Box(-np.inf, np.inf, (D,), np.float32)
        super().__init__(name, box, box, dynamics)

    def observe(self, s):
        return np.asarray(s, np.float32)

    def act(self, o):
        return o

    def can_start(self, s):
        return True

    def termination(self, s):
        return 1.0


class _FirstDim:
    def score(self, states):
        return np.tanh(np.asarray(states)[:, 0])


def _blas_threads() -> list[int]:
    return [lib.get_num_threads() for lib in blas_libraries()]


def _set_blas(n: int) -> None:
    for lib in blas_libraries():
        lib.set_num_threads(n)


def test_inference_threads_sets_blas_to_one_and_restores_it():
    before = _blas_threads()
    try:
        _set_blas(2)
        assert _threads_differ(1)
        with inference_threads(1):
            assert _blas_threads() == [1] * len(before)
        assert _blas_threads() == [2] * len(before)
        with inference_threads(None):
            assert _blas_threads() == [2] * len(before)
    finally:
        for lib, n in zip(blas_libraries(), before):
            lib.set_num_threads(n)


def test_decisions_do_not_depend_on_the_process_blas_threads():
    """Outcome models with one start state run a (1 x 64) @ (64 x out) product per member, which OpenBLAS
    splits differently over 1 and 2 threads; deciding with one thread gives the same bits either way."""
    models = [MLPOutcomeModel(StateSpec(D), OutcomeConfig(hidden=64, ensemble=3, seed=i)) for i in range(4)]
    composer = Composer([_ModelSkill(f"s{i}", m) for i, m in enumerate(models)], _FirstDim(), IdentityEncoder(),
                        ComposerConfig(horizon=3, n_samples=6))
    states = np.random.default_rng(0).standard_normal((20, D))
    before = _blas_threads()
    runs = []
    try:
        for n in (1, 2):
            _set_blas(n)
            rng = np.random.default_rng(5)
            decs = [composer.decide(s, rng) for s in states]
            runs.append(([d.chosen for d in decs], [d.scores for d in decs],
                         [{k: v.tobytes() for k, v in d.predicted.items()} for d in decs]))
            assert _blas_threads() == [n] * len(before)  # restored after each decision
    finally:
        for lib, n in zip(blas_libraries(), before):
            lib.set_num_threads(n)
    assert runs[0] == runs[1]
    assert len(set(runs[0][0])) > 1  # the states really lead to different choices
