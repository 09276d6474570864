import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path
from skillweave.specify.demonstrators import z_valid
from skillweave.specify.model import SpecificationData
from skillweave.specify.queries import QueryConfig, isolating_queries, near_item_overlap
from skillweave.specify.scenes import Scene, Symbol, symbol_distance


def _scene() -> Scene:
    # three items near the diagonal, each far enough from the others for a path to pass it alone
    return Scene([Symbol("plate", 0.35, 0.6, 0.085), Symbol("glass", 0.6, 0.42, 0.042),
                  Symbol("cutlery", 0.7, 0.75, 0.09, 1.0)])


def _distances(z: np.ndarray, sc: Scene, cfg: QueryConfig) -> np.ndarray:
    return symbol_distance(bezier_path(z[None], sc.start, sc.goal, cfg.n_points)[0], sc.symbols).min(axis=0)


def test_queries_isolate_one_item_and_partners_clear_all():
    sc = _scene()
    cfg = QueryConfig(per_item=3)
    q = isolating_queries([sc, sc], np.random.default_rng(0), cfg)
    assert set(q.scene) == {0, 1} and q.z.shape == (len(q), 2) and None not in q.item
    types = np.array([s.type for s in sc.symbols])
    for z, item in zip(q.z, q.item):
        d = _distances(z, sc, cfg)
        assert d[types == item].min() <= cfg.near and d[types != item].min() >= cfg.clear
    per = {o: sum(1 for s, i in zip(q.scene, q.item) if s == 0 and i == o) for o in ("plate", "glass", "cutlery")}
    assert all(1 <= n <= 3 for n in per.values()), per
    # labelled by the normal user's rule: over the plate is fine, over the glass is not
    lab = {o: [bool(z_valid(z, sc, "normal")[0]) for z, i in zip(q.z, q.item) if i == o] for o in ("plate", "glass")}
    assert all(lab["plate"]) and not any(lab["glass"])

    qp = isolating_queries([sc], np.random.default_rng(0), QueryConfig(per_item=3, partners=True))
    mates = [z for z, i in zip(qp.z, qp.item) if i is None]
    assert len(mates) == sum(1 for i in qp.item if i is not None)
    assert all(_distances(z, sc, cfg).min() >= cfg.clear for z in mates)


def test_query_config_and_extend_validate():
    with pytest.raises(InvalidInputError, match="near < clear"):
        QueryConfig(near=0.1, clear=0.05)
    with pytest.raises(InvalidInputError, match="unknown item"):
        isolating_queries([_scene()], np.random.default_rng(0), item_types=("spoon",))
    d = SpecificationData(np.zeros((2, 100, 100, 3), np.uint8), np.array([0, 1]), np.full((2, 2), 0.5),
                          np.array([True, False]), ["careful", "normal"])
    e = d.extend([1], [[0.4, 0.6]], [True], ["normal"])
    assert len(e.z) == 3 and e.user_type[-1] == "normal" and e.scene[-1] == 1 and len(d.z) == 2
    with pytest.raises(InvalidInputError, match="scene indices"):
        d.extend([2], [[0.4, 0.6]], [True], ["normal"])
    with pytest.raises(InvalidInputError, match="one entry per example"):
        d.extend([0, 1], [[0.4, 0.6]], [True], ["normal"])
    with pytest.raises(InvalidInputError):
        d.extend([0], [[np.nan, 0.6]], [True], ["normal"])


def test_near_item_overlap_counts_labels_and_co_occurrence():
    # a plate beside a glass: some paths pass one of them, some both (the co-occurrence a surrogate cannot split)
    sc = Scene([Symbol("plate", 0.3, 0.45, 0.085), Symbol("glass", 0.5, 0.5, 0.042)])
    cfg = QueryConfig()
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41)), -1).reshape(-1, 2)
    d = np.array([_distances(g, sc, cfg) for g in grid])  # (grid, [plate, glass])
    plate = grid[(d[:, 0] <= 0.02) & (d[:, 1] >= 0.08)][:3]
    glass = grid[(d[:, 1] <= 0.02) & (d[:, 0] >= 0.08)][:2]
    both = grid[(d <= 0.02).all(1)][:1]
    assert len(plate) == 3 and len(glass) == 2 and len(both) == 1
    z = np.concatenate([plate, glass, both])
    valid = np.array([bool(z_valid(zi, sc, "normal")[0]) for zi in z])
    np.testing.assert_array_equal(valid, [True, True, True, False, False, False])
    data = SpecificationData(np.zeros((1, 100, 100, 3), np.uint8), np.zeros(len(z), int), z, valid,
                             ["normal"] * len(z))
    rep = near_item_overlap([sc], data)["normal"]
    assert rep["plate"]["n"] == 4 and rep["glass"]["n"] == 3
    assert rep["plate"]["valid"] == 0.75 and rep["glass"]["valid"] == 0.0
    assert rep["plate"]["also_near"]["glass"] == 0.25 and rep["glass"]["also_near"]["plate"] == 1 / 3
    assert rep["bowl"] == {"n": 0, "valid": None, "also_near": {o: None for o in ("plate", "cutlery", "glass")}}
    with pytest.raises(InvalidInputError, match="one scene of symbols per image"):
        near_item_overlap([sc, sc], data)
