import numpy as np
import pytest

from skillweave.interact.nodes import NodeConfig, NodeGraph, NodeSet, best_iou, disc_iou
from skillweave.interact.salience import (
    RegionExpert,
    salience_by_avoidance,
    salience_by_query,
    sample_limited_exp,
)


def _demos(n=4, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 3, 31)[:, None]
    return [np.hstack([t, 0.1 * rng.normal(size=(31, 1))]) for _ in range(n)]


def test_nodes_hold_one_observation_per_demo_and_enclose_them():
    demos = _demos()
    ns = NodeSet.from_demonstrations(demos[:2], NodeConfig(stride=5))
    assert len(ns) == 7 and ns.n_demos == 2
    r_before = ns.radii.copy()
    for d in demos[2:]:
        ns.update(d)
    assert ns.n_demos == 4
    for node in ns.nodes:
        assert node.points.shape == (4, 2)
        assert np.all(np.linalg.norm(node.points - node.center, axis=1) <= node.radius + 1e-9)
    assert np.all(ns.radii >= r_before - 1e-12)  # nodes only grow as demonstrations are added


def test_graph_prunes_to_demonstrated_transitions():
    g = NodeGraph(4)
    assert g.n_edges == 6
    g.prune([np.array([0, 0, 1, -1, 2, 3]), np.array([0, 1, 1, 2])])
    assert g.n_edges == 3
    assert g.adjacency[0, 1] and g.adjacency[1, 2] and g.adjacency[2, 3] and not g.adjacency[0, 3]


def test_disc_iou():
    assert disc_iou(np.zeros(2), 1.0, np.zeros(2), 1.0) == pytest.approx(1.0)
    assert disc_iou(np.zeros(2), 1.0, np.array([3.0, 0]), 1.0) == 0.0
    assert disc_iou(np.zeros(2), 0.5, np.zeros(2), 1.0) == pytest.approx(0.25)
    # Monte-Carlo check of a partial overlap.
    rng = np.random.default_rng(0)
    pts = rng.uniform(-2, 3, size=(400_000, 2))
    a = np.linalg.norm(pts, axis=1) < 1
    b = np.linalg.norm(pts - [1.0, 0.0], axis=1) < 1.2
    assert disc_iou(np.zeros(2), 1.0, np.array([1.0, 0]), 1.2) == pytest.approx((a & b).sum() / (a | b).sum(), abs=5e-3)
    assert best_iou(np.array([[5.0, 5], [0, 0]]), np.array([1.0, 1.0]), np.zeros(2), 1.0) == pytest.approx(1.0)


def test_sample_limited_exp_stays_inside_and_concentrates_at_centre():
    rng = np.random.default_rng(0)
    c = np.array([1.0, -2.0, 0.5])
    s = sample_limited_exp(c, 0.4, 5000, rng)
    d = np.linalg.norm(s - c, axis=1)
    assert s.shape == (5000, 3) and d.max() < 0.4
    # Truncated Exp(scale r) on [0, r): mean r(1 − 2/e)/(1 − 1/e) ≈ 0.418 r.
    assert d.mean() == pytest.approx(0.4 * (1 - 2 / np.e) / (1 - 1 / np.e), rel=0.03)
    assert np.allclose(sample_limited_exp(c, 0.0, 3, rng), c)


def test_query_salience_with_simulated_expert():
    expert = RegionExpert(np.array([[0.0, 0.0]]), 0.2)
    centers = np.array([[0.05, 0.0], [1.0, 1.0]])
    flags = salience_by_query(centers, np.array([0.2, 0.3]), expert, 20, np.random.default_rng(0))
    assert flags.tolist() == [True, False] and expert.n_questions == 2


class _ToySim:
    """Node 0 can be avoided by successful rollouts; node 1 only by failing ones."""

    def rollout(self, n, centers, rng):
        md = np.zeros((n, 2))
        md[:, 0] = rng.uniform(0, 1.0, n)
        success = rng.random(n) < 0.5
        md[:, 1] = np.where(success, 0.05, 5.0)
        return md, success


def test_avoidance_salience_ignores_failing_rollouts():
    res = salience_by_avoidance(
        np.zeros((2, 2)), np.array([0.5, 0.5]), _ToySim(), 1000, np.random.default_rng(0), chunk=300
    )
    assert res.salient.tolist() == [False, True]
    assert res.n_candidates == 1000
    assert res.clearance[0] > 0 > res.clearance[1]
