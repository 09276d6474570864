"""Checkpoint loading refuses corrupt files with errors naming them: truncation, bit flips, bad stats."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from skillweave.core.episode import Episode
from skillweave.core.validation import InvalidInputError
from skillweave.dynamics import MLPDynamics
from skillweave.networks.checkpoint import WEIGHTS_HASH_KEY, file_sha256
from skillweave.scoring import GoalScoreEstimator, GSEConfig

torch.set_num_threads(1)


def _gse_checkpoint(path: Path) -> tuple[GoalScoreEstimator, np.ndarray]:
    rng = np.random.default_rng(0)
    demos = [Episode({"observation.state": np.stack([np.linspace(0, 1, t), rng.normal(0, 0.1, t)], 1)})
             for t in (12, 15, 18)]
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), epochs=2, n_mixtures=2))
    gse.fit(demos)
    gse.save(path)
    return gse, demos[0]["observation.state"]


def test_round_trip_stores_and_checks_content_hashes(tmp_path):
    gse, x = _gse_checkpoint(tmp_path / "g")
    cfg = json.loads((tmp_path / "g" / "config.json").read_text())
    assert cfg[WEIGHTS_HASH_KEY] == file_sha256(tmp_path / "g" / "model.safetensors")
    assert "normalization_sha256" in cfg
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a hashed checkpoint loads without any warning
        again = GoalScoreEstimator.load(tmp_path / "g")
    np.testing.assert_allclose(again.score(x), gse.score(x), atol=1e-6)


def test_truncated_weights_are_named(tmp_path):
    _gse_checkpoint(tmp_path / "g")
    w = tmp_path / "g" / "model.safetensors"
    w.write_bytes(w.read_bytes()[: w.stat().st_size // 2])
    with pytest.raises(InvalidInputError, match=r"model\.safetensors is corrupt"):
        GoalScoreEstimator.load(tmp_path / "g")


def test_truncated_weights_without_hash_are_named(tmp_path):
    _gse_checkpoint(tmp_path / "g")
    cfg = json.loads((tmp_path / "g" / "config.json").read_text())
    del cfg[WEIGHTS_HASH_KEY]
    (tmp_path / "g" / "config.json").write_text(json.dumps(cfg))
    w = tmp_path / "g" / "model.safetensors"
    w.write_bytes(w.read_bytes()[:100])
    with pytest.warns(UserWarning, match="integrity is not checked"), \
            pytest.raises(InvalidInputError, match=r"model\.safetensors is not a readable safetensors"):
        GoalScoreEstimator.load(tmp_path / "g")


def test_a_single_bit_flip_is_detected(tmp_path):
    _gse_checkpoint(tmp_path / "g")
    w = tmp_path / "g" / "model.safetensors"
    data = bytearray(w.read_bytes())
    data[-3] ^= 0x40  # inside the last float's exponent: would load as a huge or NaN weight
    w.write_bytes(bytes(data))
    with pytest.raises(InvalidInputError, match="corrupt or was changed after saving"):
        GoalScoreEstimator.load(tmp_path / "g")


def test_old_checkpoint_without_hash_loads_with_a_warning(tmp_path):
    gse, x = _gse_checkpoint(tmp_path / "g")
    cfg = json.loads((tmp_path / "g" / "config.json").read_text())
    del cfg[WEIGHTS_HASH_KEY], cfg["normalization_sha256"]
    (tmp_path / "g" / "config.json").write_text(json.dumps(cfg))
    with pytest.warns(UserWarning) as caught:
        again = GoalScoreEstimator.load(tmp_path / "g")
    said = " | ".join(str(w.message) for w in caught)
    assert "no weights_sha256" in said and "no normalization_sha256" in said
    np.testing.assert_allclose(again.score(x), gse.score(x), atol=1e-6)


def test_nan_weights_are_rejected_even_with_a_matching_hash(tmp_path):
    _gse_checkpoint(tmp_path / "g")
    w = tmp_path / "g" / "model.safetensors"
    t = load_file(str(w))
    name = sorted(t)[0]
    t[name] = t[name].clone()
    t[name].view(-1)[0] = float("nan")
    save_file(t, str(w))
    cfg = json.loads((tmp_path / "g" / "config.json").read_text())
    cfg[WEIGHTS_HASH_KEY] = file_sha256(w)  # a checkpoint saved from a model that had diverged
    (tmp_path / "g" / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(InvalidInputError, match=rf"tensor {name!r} holds 1 NaN/inf"):
        GoalScoreEstimator.load(tmp_path / "g")


def _rewrite_stats(d: Path, stats: object) -> None:
    (d / "normalization.json").write_text(stats if isinstance(stats, str) else json.dumps(stats))
    cfg = json.loads((d / "config.json").read_text())
    cfg["normalization_sha256"] = file_sha256(d / "normalization.json")  # a consistent, wrong file
    (d / "config.json").write_text(json.dumps(cfg))


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda s: "{not json", r"normalization\.json is not valid JSON"),
        (lambda s: {"a": 1}, r"normalization\.json must hold a list"),
        (lambda s: [{**s[0], "mean": s[0]["mean"][:1]}], r"normalization\.json \[0\]: mean has shape \(1,\)"),
        (lambda s: [{**s[0], "std": [1.0, 0.0]}], r"normalization\.json \[0\]: std must be > 0"),
        (lambda s: [{**s[0], "std": [1.0, -2.0]}], r"std must be > 0"),
        (lambda s: [{**s[0], "mean": [0.0, None]}], r"mean must be a list of numbers|mean holds NaN"),
        (lambda s: [{**s[0], "frame_shape": [0]}], r"frame_shape must be"),
        (lambda s: [{"mean": [0.0, 0.0]}], r"expected an object with frame_shape, mean, std"),
    ],
)
def test_bad_normalization_stats_are_named(tmp_path, edit, match):
    _gse_checkpoint(tmp_path / "g")
    stats = json.loads((tmp_path / "g" / "normalization.json").read_text())
    _rewrite_stats(tmp_path / "g", edit(stats))
    with pytest.raises(InvalidInputError, match=match):
        GoalScoreEstimator.load(tmp_path / "g")


def test_edited_normalization_file_fails_its_hash(tmp_path):
    _gse_checkpoint(tmp_path / "g")
    p = tmp_path / "g" / "normalization.json"
    stats = json.loads(p.read_text())
    stats[0]["mean"][0] += 1.0
    p.write_text(json.dumps(stats))
    with pytest.raises(InvalidInputError, match=r"normalization\.json is corrupt"):
        GoalScoreEstimator.load(tmp_path / "g")


def _mlp_with_stats(d: Path, **stats: np.ndarray) -> Path:
    m = MLPDynamics(3, 8)
    for k, v in stats.items():
        setattr(m, k, v)
    return m.save(d)


@pytest.mark.parametrize(
    ("stats", "match"),
    [
        ({"in_mean": np.zeros(1, np.float32)}, r"normalization\.json: in_mean must be 3 finite values, got \[0\.0\]"),
        ({"in_std": np.ones(1, np.float32)}, r"in_std must be 3 finite values > 0"),
        ({"out_scale": np.full(1, 0.1, np.float32)}, r"out_scale must be 3 finite values > 0"),
        ({"in_std": np.array([1, 0, 1], np.float32)}, r"normalization\.json: in_std must be 3 finite values > 0"),
        ({"out_scale": np.array([0.1, -0.1, 0.1], np.float32)}, r"out_scale must be .* > 0"),
    ],
)
def test_mlp_dynamics_rejects_misshaped_or_zero_stats(tmp_path, stats, match):
    d = _mlp_with_stats(tmp_path / "m", **stats)
    with pytest.raises(InvalidInputError, match=match):
        MLPDynamics.load(d)


def test_mlp_dynamics_round_trip_still_works(tmp_path):
    m = MLPDynamics(3, 8, seed=4)
    again = MLPDynamics.load(m.save(tmp_path / "m"))
    x = np.random.default_rng(0).normal(size=(4, 3))
    np.testing.assert_allclose(again.predict_mean(x), m.predict_mean(x))


def test_bad_config_json_is_named(tmp_path):
    d = MLPDynamics(3, 8).save(tmp_path / "m")
    (d / "config.json").write_text("[1, 2")
    with pytest.raises(InvalidInputError, match=r"config\.json is not valid JSON"):
        MLPDynamics.load(d)
    (d / "config.json").write_text("[1, 2]")
    with pytest.raises(InvalidInputError, match=r"config\.json must hold a JSON object"):
        MLPDynamics.load(d)
