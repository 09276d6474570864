"""The specification model on planning states: the PathValidity adapter, a goal-scorer term and an
initiation guard, on tabletop scenes with a model fitted at a tiny config."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.core import IdentityEncoder, Skill
from skillweave.dynamics import AnalyticDynamics
from skillweave.scoring import SpecificationTerm, WeightedScorer
from skillweave.scoring.oracle import ProgressOracle
from skillweave.skills import SpecificationGuard
from skillweave.specify.demonstrators import is_valid
from skillweave.specify.model import SpecificationConfig, SpecificationModel
from skillweave.specify.tabletop import make_split
from skillweave.specify.validity import PathValidity

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def fitted():
    split = make_split(np.random.default_rng(0), 10, 16, "train", user_types=("careful",))
    model = SpecificationModel(SpecificationConfig(user_types=("careful",), steps=100, seed=0)).fit(split.all())
    return split, model


@pytest.fixture(scope="module")
def waypoints(fitted):
    """In scene 0: a waypoint whose way start → w → goal is valid for 'careful' (rule and model agree) and
    one whose way is invalid."""
    split, model = fitted
    pv = PathValidity(model, split.images[0], "careful")
    w = np.random.default_rng(1).uniform(0.1, 0.9, (200, 2))
    p = pv.proba_states(w)
    truth = is_valid([pv.complete(x[None]) for x in w], split.scenes[0], "careful")
    good, bad = np.flatnonzero(truth & (p > 0.8)), np.flatnonzero(~truth & (p < 0.2))
    assert len(good) and len(bad)
    return pv, w[good[0]], w[bad[0]]


def test_adapter_completes_paths_and_agrees_with_the_user_types_rule(fitted):
    split, model = fitted
    pv = PathValidity(model, split.images[0], "careful")
    traj = pv.complete(np.array([[0.3, 0.6], [0.4, 0.7]]))
    assert np.allclose(traj[0], model.cfg.start) and np.allclose(traj[-1], model.cfg.goal) and len(traj) > 10
    rng = np.random.default_rng(2)
    accs = []
    for i in range(3):  # waypoint ways in three training scenes, judged by the model vs the demonstrator's rule
        pv.set_scene(split.images[i])
        w = rng.uniform(0.1, 0.9, (60, 2))
        truth = is_valid([pv.complete(x[None]) for x in w], split.scenes[i], "careful")
        accs.append(((pv.proba_states(w) > 0.5) == truth).mean())
    assert np.mean(accs) > 0.85, accs
    # planning states in robot units: columns (2, 3), scaled into table units
    scaled = PathValidity(model, split.images[0], "careful", dims=(2, 3), scale=0.5, offset=0.0)
    states = np.concatenate([np.zeros((60, 2)), 2 * w], axis=1)
    pv.set_scene(split.images[0])
    np.testing.assert_allclose(scaled.proba_states(states), pv.proba_states(w), atol=1e-6)
    with pytest.raises(Exception, match="unknown user type"):
        PathValidity(model, split.images[0], "reckless")


def test_specification_term_in_a_weighted_scorer_prefers_the_valid_way(waypoints):
    pv, good, bad = waypoints
    states = np.array([[*good, 0.5], [*bad, 0.5]])  # (x, y, progress): equal progress
    term = SpecificationTerm(pv)
    p = term.score(states)
    assert p[0] > 0.8 > 0.2 > p[1]
    g = WeightedScorer([(ProgressOracle(0, 1, dim=2), 1.0), (term, 0.5)])
    np.testing.assert_allclose(g.score(states), (0.5 + 0.5 * p) / 1.5)
    assert g.score(states)[0] > g.score(states)[1]


class Reach(Skill):
    """Moves the table point towards ``target`` and raises progress (dim 2) by ``rate`` per step."""

    def __init__(self, name: str, target: np.ndarray, rate: float) -> None:
        def step(s, rng):
            d = target - s[:, :2]
            n = np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
            out = s.copy()
            out[:, :2] += d / n * np.minimum(n, 0.08)
            out[:, 2] += rate
            return out

        super().__init__(name, gym.spaces.Box(-np.inf, np.inf, (3,)), gym.spaces.Box(-1, 1, (2,)),
                         AnalyticDynamics(step))

    def observe(self, s):
        return np.asarray(s, np.float32)

    def act(self, o):
        return np.zeros(2)

    def can_start(self, s):
        return True

    def termination(self, s):
        return 1.0


def test_guard_refuses_a_skill_whose_predicted_way_is_invalid(waypoints):
    pv, good, bad = waypoints
    start = np.array([*pv.start, 0.0])
    fast_bad, slow_good = Reach("via_bad", bad, 0.1), Reach("via_good", good, 0.05)
    cfg = ComposerConfig(horizon=10, n_samples=2)
    plain = Composer([fast_bad, slow_good], ProgressOracle(0, 1, dim=2), IdentityEncoder(), cfg)
    assert plain.decide(start, np.random.default_rng(0)).chosen == "via_bad"  # progress alone
    guarded = [SpecificationGuard(s, pv, IdentityEncoder(), horizon=10) for s in (fast_bad, slow_good)]
    dec = Composer(guarded, ProgressOracle(0, 1, dim=2), IdentityEncoder(), cfg).decide(start, np.random.default_rng(0))
    assert dec.applicable == {"via_bad": False, "via_good": True} and dec.chosen == "via_good"
    assert guarded[0].last_validity < 0.5 <= guarded[1].last_validity


def test_margin_takes_the_least_validity_of_the_bowed_copies(fitted):
    split, model = fitted
    plain = PathValidity(model, split.images[0], "careful")
    safe = PathValidity(model, split.images[0], "careful", margin=0.03)
    w = np.random.default_rng(5).uniform(0.1, 0.9, (40, 2))
    p, q = plain.proba_states(w), safe.proba_states(w)
    assert q.shape == p.shape and np.all(q <= p + 1e-9) and np.any(q < p - 1e-3)
    assert np.allclose(PathValidity(model, split.images[0], "careful", margin=0.0).proba_states(w), p)
    path = np.stack([np.linspace(0.08, 0.92, 30)] * 2, -1)
    from skillweave.specify.validity import _bow

    bowed = _bow(path, 0.03)
    assert np.allclose(bowed[[0, -1]], path[[0, -1]]) and abs(np.abs(bowed - path).max() * np.sqrt(2) - 0.03) < 0.01
    with pytest.raises(Exception, match="margin"):
        PathValidity(model, split.images[0], "careful", margin=-1.0)
