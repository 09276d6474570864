import json

import numpy as np
import pytest
import torch

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.scoring import GoalScoreEstimator, GSEConfig, coverage, mixture_nll, spearman

torch.set_num_threads(1)


def _vector_demo(T: int, rng, slow_first: bool | None = None) -> Episode:
    """A 2-D state moving along a curve. ``slow_first`` True/False: the first/second half of the path
    takes 75 % of the time, so the same state is reached at different normalised times."""
    tau = np.linspace(0, 1, T)
    if slow_first is None:
        s = tau
    elif slow_first:
        s = np.where(tau < 0.75, tau / 0.75 * 0.5, 0.5 + (tau - 0.75) / 0.25 * 0.5)
    else:
        s = np.where(tau < 0.25, tau / 0.25 * 0.5, 0.5 + (tau - 0.25) / 0.75 * 0.5)
    x = np.stack([s, np.sin(2 * s)], 1) + rng.normal(0, 0.01, (len(s), 2))
    return Episode({"observation.state": x})


def _image_demo(T: int, rng, size: int = 16) -> Episode:
    imgs = np.zeros((T, size, size, 3), np.uint8)
    for t in range(T):
        c = round(t / (T - 1) * (size - 4))
        imgs[t, 4:8, c : c + 4] = 255
    return Episode({"observation.images.a": imgs, "observation.images.b": imgs[:, ::-1]})


def test_vector_gse_ranks_held_out_progress():
    rng = np.random.default_rng(0)
    demos = [_vector_demo(T, rng) for T in (30, 45, 60, 38, 52)]
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), epochs=60, n_mixtures=8))
    rep = gse.fit(demos)
    assert rep.epochs_run == 60 and not rep.stopped_early
    held = _vector_demo(41, rng)
    pred = gse.score(held["observation.state"])
    assert pred.shape == (41,) and pred.min() >= 0 and pred.max() <= 1
    assert spearman(pred, held.progress()) > 0.95
    dist = gse.distribution(held["observation.state"])
    assert dist.weights.shape == (41, 8)
    np.testing.assert_allclose(dist.weights.sum(1), 1, atol=1e-5)
    assert coverage(dist, held.progress(), 0.9) > 0.5


def test_mdn_beats_unimodal_regressor_on_demos_of_different_speeds():
    # Slow-then-fast and fast-then-slow demos: mid-path states carry two progress labels (0.25 and 0.75).
    rng = np.random.default_rng(1)
    demos = [_vector_demo(T, rng, slow_first=i % 2 == 0) for i, T in enumerate((40, 50, 60, 45, 55))]
    held = [_vector_demo(48, rng, slow_first=True), _vector_demo(52, rng, slow_first=False)]
    x = np.concatenate([h["observation.state"] for h in held])
    y = np.concatenate([h.progress() for h in held])
    nll = {}
    for k in (1, 24):
        gse = GoalScoreEstimator(
            GSEConfig(feature_keys=("observation.state",), epochs=100, n_mixtures=k, input_noise=0.1)
        )
        gse.fit(demos)
        nll[k] = mixture_nll(gse.distribution(x), y)
    assert nll[24] < nll[1] - 0.2, nll


def test_multi_camera_image_gse_save_load_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    demos = [_image_demo(T, rng) for T in (12, 16, 20)]
    cfg = GSEConfig(
        feature_keys=("observation.images.a", "observation.images.b"),
        epochs=15,
        batch_size=16,
        feature_dim=16,
        n_mixtures=4,
        patience=3,
        val_fraction=0.2,
    )
    gse = GoalScoreEstimator(cfg)
    rep = gse.fit(demos)
    assert rep.epochs_run <= 15 and len(rep.val_loss) == rep.epochs_run
    inputs = {k: demos[0][k] for k in cfg.feature_keys}
    before = gse.score(inputs)
    gse.save(tmp_path / "gse")
    assert {p.name for p in (tmp_path / "gse").iterdir()} == {"config.json", "model.safetensors", "normalization.json"}
    again = GoalScoreEstimator.load(tmp_path / "gse")
    np.testing.assert_allclose(again.score(inputs), before, atol=1e-6)
    with pytest.raises(InvalidInputError, match="pass a dict"):
        again.score(demos[0]["observation.images.a"])


def test_bad_inputs_name_the_problem(tmp_path):
    rng = np.random.default_rng(0)
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.images.a",), epochs=1, feature_dim=8))
    with pytest.raises(InvalidInputError, match="empty"):
        gse.fit([])
    one = Episode({"observation.images.a": np.zeros((1, 16, 16, 3), np.uint8)})
    with pytest.raises(InvalidInputError, match="single frame"):
        gse.fit([_image_demo(10, rng), one])
    gray = Episode({"observation.images.a": np.zeros((10, 16, 16, 1), np.uint8)})
    with pytest.raises(InvalidInputError, match="per-frame shape"):
        gse.fit([_image_demo(10, rng), gray])
    with pytest.raises(InvalidInputError, match="NaN"):
        bad = np.zeros((5, 16, 16, 3), np.float32)
        bad[3, 0, 0, 0] = np.nan
        Episode({"observation.images.a": bad})
    gse.fit([_image_demo(10, rng), _image_demo(12, rng)])
    with pytest.raises(InvalidInputError, match="does not match the trained shape"):
        gse.score(np.zeros((2, 32, 32, 3), np.uint8))
    with pytest.raises(InvalidInputError, match="NaN"):
        x = np.zeros((2, 16, 16, 3), np.float32)
        x[1] = np.nan
        gse.score(x)
    gse.save(tmp_path / "g")
    cfg = json.loads((tmp_path / "g" / "config.json").read_text())
    cfg["config"]["feature_dim"] = 12
    (tmp_path / "g" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(InvalidInputError, match=r"does not match model\.safetensors"):
        GoalScoreEstimator.load(tmp_path / "g")
    with pytest.raises(InvalidInputError, match=r"no config\.json"):
        GoalScoreEstimator.load(tmp_path / "missing")


def test_view_ensemble_scorer_averages_views_on_their_own_columns():
    from skillweave.scoring import ViewEnsembleScorer

    class First:
        def score(self, s):
            return s[:, 0]

    states = np.array([[0.2, 9.0, 0.6], [0.4, 9.0, 1.0]])
    ens = ViewEnsembleScorer([(First(), slice(0, 1)), (First(), np.array([2]))])
    np.testing.assert_allclose(ens.score(states), [0.4, 0.7])
    weighted = ViewEnsembleScorer([(First(), slice(0, 1)), (First(), np.array([2]))], weights=[3, 1])
    np.testing.assert_allclose(weighted.score(states), [0.3, 0.55])
    with pytest.raises(InvalidInputError, match="at least one"):
        ViewEnsembleScorer([])
    with pytest.raises(InvalidInputError, match="non-negative"):
        ViewEnsembleScorer([(First(), slice(0, 1))], weights=[-1])
    with pytest.raises(InvalidInputError, match=r"shape \(N, d\)"):
        ens.score(np.zeros(3))
