import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.interact.policy import GPPolicy, GPPolicyConfig


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 6, size=(n, 3))
    y = 0.05 * np.stack([np.sin(x[:, 0]), np.cos(x[:, 1])], axis=1)
    return x, y


def test_numpy_backend_matches_sklearn_and_incremental_matches_fresh():
    x, y = _data()
    q = np.random.default_rng(1).uniform(0, 6, size=(50, 3))
    ref = GPPolicy(GPPolicyConfig(backend="sklearn")).fit(x, y).predict(q)
    inc = GPPolicy()
    inc.fit(x[:200], y[:200])
    inc.fit(x, y)  # extends the previous training set: block Cholesky update
    assert inc._model.appended  # type: ignore[union-attr]
    fresh = GPPolicy().fit(x, y)
    assert not fresh._model.appended  # type: ignore[union-attr]
    np.testing.assert_allclose(inc.predict(q), ref, atol=1e-10)
    np.testing.assert_allclose(fresh.predict(q), ref, atol=1e-10)


def test_gpytorch_backend_matches_sklearn():
    x, y = _data(120)
    q = np.random.default_rng(2).uniform(0, 6, size=(10, 3))
    ref = GPPolicy(GPPolicyConfig(backend="sklearn")).fit(x, y).predict(q)
    got = GPPolicy(GPPolicyConfig(backend="gpytorch")).fit(x, y).predict(q)
    np.testing.assert_allclose(got, ref, atol=1e-6)


def test_interpolates_demonstrated_steps_and_limits_norm():
    x, y = _data()
    pol = GPPolicy().fit(x, y)
    assert np.abs(pol.predict(x[:20]) - y[:20]).max() < 5e-3
    big = GPPolicy(GPPolicyConfig(max_action_norm=0.01)).fit(x, 10 * y)
    assert np.linalg.norm(big.predict(x), axis=1).max() <= 0.01 + 1e-12


def test_unfitted_far_and_bad_inputs():
    pol = GPPolicy()
    assert np.all(pol.act(np.zeros(3)) == 0)
    x, y = _data()
    pol.fit(x, y)
    assert np.linalg.norm(pol.act(np.array([100.0, 100.0, 100.0]))) < 1e-8  # RBF mean reverts to 0
    with pytest.raises(InvalidInputError):
        pol.predict(np.zeros((1, 2)))
    with pytest.raises(InvalidInputError):
        pol.fit(x, y[:-1])
    with pytest.raises(InvalidInputError):
        GPPolicyConfig(backend="tensorflow")


def test_context_kernel_equals_one_gp_with_far_apart_contexts():
    # δ-kernel on the context column == one RBF GP where contexts are 100 lengthscales apart.
    x, y = _data(240)
    ctx = np.repeat(np.arange(3.0), 80)[:, None]
    q = np.column_stack([np.random.default_rng(3).uniform(0, 6, size=(30, 3)), np.tile(np.arange(3.0), 10)])
    grouped = GPPolicy(GPPolicyConfig(context_dims=1)).fit(np.hstack([x, ctx]), y)
    joint = GPPolicy().fit(np.hstack([x, 100 * ctx]), y)
    np.testing.assert_allclose(grouped.predict(q), joint.predict(q * [1, 1, 1, 100]), atol=1e-10)
    assert np.all(grouped.predict(np.array([[1.0, 1.0, 1.0, 7.0]])) == 0)  # unseen context
