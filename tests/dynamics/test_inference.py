"""Batched inference of the learned models: the cached, stacked fast paths draw exactly what the plain
formulation draws (a bit-for-bit oracle of the code before the stacks were cached), a replaced array is
used at once, an in-place edit fails loudly, and the failure diagnostic reuses the last forward pass."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest

from skillweave.core.interfaces import StateSpec
from skillweave.dynamics import stacking
from skillweave.dynamics.mlp import LOG_STD_MAX as STEP_MAX
from skillweave.dynamics.mlp import LOG_STD_MIN as STEP_MIN
from skillweave.dynamics.mlp import MLPDynamics
from skillweave.dynamics.outcome import LOG_STD_MAX, LOG_STD_MIN, N_STATUS, MLPOutcomeModel, OutcomeConfig

MIXED = StateSpec(6, binary=(1, 4), categorical={2: 3, 5: 4})


def _reference_outcome(models, states, n_samples, rng):
    """The plain formulation: stack every call, gather with take_along_axis."""
    m0 = models[0]
    x = m0.layout.features(states).astype(np.float32)
    h = np.stack([(x - m.in_mean) / m.in_std for m in models])
    h = np.broadcast_to(h[:, None], (len(models), m0.config.ensemble, *h.shape[1:]))
    for i in range(len(m0.weights)):
        h = np.matmul(h, np.stack([m.weights[i] for m in models])) + np.stack([m.biases[i] for m in models])
        if i < len(m0.weights) - 1:
            h = np.tanh(h)
    n_m, b, lay = len(models), len(states), m0.layout
    p = m0._params(h[:, np.arange(n_samples) % h.shape[1]].transpose(0, 2, 1, 3))
    status = np.argmax(p["status"] + rng.gumbel(size=p["status"].shape), -1)
    w = np.take_along_axis(p["w"][..., 0], status[..., None, None], axis=-2)[..., 0, :]
    comp = np.argmax(w + rng.gumbel(size=w.shape), -1)

    def pick(a):
        a = np.take_along_axis(a, status[..., None, None, None], axis=-3)[..., 0, :, :]
        return np.take_along_axis(a, comp[..., None, None], axis=-2)[..., 0, :]

    end = np.broadcast_to(states[None, :, None, :], (n_m, b, n_samples, states.shape[1])).copy()
    if len(lay.cont):
        mu, ls = pick(p["mu"]), np.clip(pick(p["ls"]), LOG_STD_MIN, LOG_STD_MAX)
        eps = rng.standard_normal(mu.shape)
        scale = np.stack([m.delta_scale for m in models])[:, None, None, :]
        end[..., lay.cont] += (mu + np.exp(ls) * eps) * scale + np.stack([m.delta_mean for m in models])[:, None, None]
    if len(lay.bin):
        logit = pick(p["bin"])
        end[..., lay.bin] = (rng.random(logit.shape) < 1.0 / (1.0 + np.exp(-logit))).astype(np.float64)
    o, logits = 0, pick(p["cat"]) if lay.cat else None
    for i, n in lay.cat:
        end[..., i] = np.argmax(logits[..., o : o + n] + rng.gumbel(size=(*logits.shape[:-1], n)), -1)
        o += n
    dmu, dls = pick(p["dmu"])[..., 0], np.clip(pick(p["dls"])[..., 0], LOG_STD_MIN, LOG_STD_MAX)
    duration = np.maximum(np.expm1(dmu + np.exp(dls) * rng.standard_normal(dmu.shape)), 0.0)
    status_probs = [np.exp(s - s.max(-1, keepdims=True)) for s in h[..., :N_STATUS]]
    status_probs = [(e / e.sum(-1, keepdims=True)).mean(0) for e in status_probs]
    return end, status, duration, status_probs


def _reference_step(models, states, n_steps, n_samples, rng):
    d, n_m = models[0].latent_dim, len(models)
    x = np.broadcast_to(np.repeat(states.astype(np.float32), n_samples, 0), (n_m, len(states) * n_samples, d)).copy()
    out, n_l = [], len(models[0].weights)
    for _ in range(n_steps):
        h = (x - np.stack([m.in_mean for m in models])[:, None]) / np.stack([m.in_std for m in models])[:, None]
        for i in range(n_l):
            h = np.matmul(h, np.stack([m.weights[i] for m in models]))
            h = h + np.stack([m.biases[i] for m in models])[:, None]
            if i < n_l - 1:
                h = np.tanh(h)
        mu, log_std = h[..., 1 : 1 + d], h[..., 1 + d :]
        eps = rng.standard_normal(mu.shape, dtype=np.float32)
        scale = np.stack([m.out_scale for m in models])[:, None]
        x = x + (mu + np.exp(np.clip(log_std, STEP_MIN, STEP_MAX)) * eps) * scale
        out.append(x)
    return np.stack(out).transpose(1, 2, 0, 3).reshape(n_m, len(states), n_samples, n_steps, d)


def _outcome_models(spec: StateSpec, n: int, k: int, m: int) -> list[MLPOutcomeModel]:
    rng = np.random.default_rng(5)
    models = []
    for i in range(n):
        mod = MLPOutcomeModel(spec, OutcomeConfig(hidden=16, n_mixtures=k, ensemble=m, seed=i))
        mod.biases = [rng.standard_normal(b.shape).astype(np.float32) for b in mod.biases]  # non-trivial outputs
        mod.in_mean = rng.standard_normal(mod.in_mean.shape).astype(np.float32)
        mod.delta_scale = (1 + rng.random(mod.delta_scale.shape)).astype(np.float32)
        models.append(mod)
    return models


def _states(spec: StateSpec, b: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    s = rng.standard_normal((b, spec.dim))
    s[:, list(spec.binary)] = rng.integers(0, 2, (b, len(spec.binary)))
    for i, n in spec.categorical.items():
        s[:, i] = rng.integers(0, n, b)
    return s


@pytest.mark.parametrize(("spec", "k", "m"), [(StateSpec(8), 3, 3), (MIXED, 2, 4), (MIXED, 1, 1)])
def test_outcome_fast_path_draws_what_the_plain_formulation_draws(spec, k, m):
    models = _outcome_models(spec, 3, k, m)
    for b, s in ((1, 16), (5, 3)):
        states = _states(spec, b)
        for _ in range(2):  # the second round reads the cached stacks
            got = MLPOutcomeModel.sample_outcome_many(models, states, s, np.random.default_rng(7))
            end, status, duration, probs = _reference_outcome(models, states, s, np.random.default_rng(7))
            for i, o in enumerate(got):
                assert np.array_equal(o.end, end[i]) and np.array_equal(o.status, status[i])
                assert np.array_equal(o.duration, duration[i])
                assert np.array_equal(models[i].status_probs(states), probs[i])  # from the memo of that pass
        paths = MLPOutcomeModel.sample_many(models, states, 4, s, np.random.default_rng(7))
        assert paths.shape == (3, b, s, 4, spec.dim)
        np.testing.assert_allclose(paths[:, :, :, -1], end, rtol=0, atol=1e-12)  # paths end on the drawn ends


def test_step_fast_path_draws_what_the_plain_formulation_draws():
    models = [MLPDynamics(6, 16, seed=i) for i in range(3)]
    states = np.random.default_rng(1).standard_normal((2, 6))
    for _ in range(2):
        got = MLPDynamics.sample_many(models, states, 5, 4, np.random.default_rng(3))
        assert np.array_equal(got, _reference_step(models, states, 5, 4, np.random.default_rng(3)))


def test_a_replaced_array_is_used_and_an_in_place_edit_fails():
    models = _outcome_models(StateSpec(4), 2, 2, 2)
    s = _states(StateSpec(4), 1)
    before = MLPOutcomeModel.sample_outcome_many(models, s, 8, np.random.default_rng(0))[1].end
    with pytest.raises(ValueError, match="read-only"):
        models[1].weights[-1][:] = 0.0
    models[1].delta_mean = models[1].delta_mean + 100.0  # replaced, not edited: the next call sees it
    after = MLPOutcomeModel.sample_outcome_many(models, s, 8, np.random.default_rng(0))[1].end
    np.testing.assert_allclose(after - before, 100.0, rtol=1e-9)


def _twin(m: MLPOutcomeModel) -> MLPOutcomeModel:
    """Another model object with the same arrays (and no memo of its own)."""
    t = MLPOutcomeModel(m.spec, m.config)
    t.weights, t.biases, t.in_mean, t.in_std = m.weights, m.biases, m.in_mean, m.in_std
    return t


def test_status_probs_memo_is_only_used_for_the_same_states_and_weights():
    a, b = _outcome_models(StateSpec(4), 2, 2, 3)
    s = _states(StateSpec(4), 2)
    MLPOutcomeModel.sample_outcome_many([a, b], s, 4, np.random.default_rng(0))  # leaves the group's memo
    assert np.array_equal(a.status_probs(s), _twin(a).status_probs(s))
    assert np.array_equal(b.status_probs(s), _twin(b).status_probs(s))
    other = s + 1.0
    assert not np.array_equal(a.status_probs(other), a.status_probs(s))
    assert np.array_equal(a.status_probs(other), _twin(a).status_probs(other))
    MLPOutcomeModel.sample_outcome_many([a, b], s, 4, np.random.default_rng(0))
    memo = b.status_probs(s)
    b.weights = [w + 1.0 for w in b.weights]  # new weights after the pass: the memo no longer applies
    assert not np.array_equal(b.status_probs(s), memo)
    assert np.array_equal(b.status_probs(s), _twin(b).status_probs(s))


def test_the_stack_cache_keeps_no_model_alive():
    models = [MLPDynamics(3, 8, seed=i) for i in range(2)]
    MLPDynamics.sample_many(models, np.zeros((1, 3)), 2, 2, np.random.default_rng(0))
    refs = [weakref.ref(m) for m in models]
    n = len(stacking._ENTRIES)
    del models
    gc.collect()
    assert all(r() is None for r in refs) and len(stacking._ENTRIES) == n - 1
