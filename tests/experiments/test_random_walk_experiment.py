"""A small configuration of the random-walk reproduction: same code path, real targets."""

from __future__ import annotations

import json
from dataclasses import replace

from skillweave.experiments.random_walk import make_config, run
from skillweave.sweep import SweepBackend


def test_random_walk_reproduction_small(tmp_path):
    cfg = replace(make_config(quick=True, seeds=12), grid=(0.0, 0.5))
    r = run(cfg, tmp_path, SweepBackend(workers=2, progress=False))
    doc = json.loads((tmp_path / "random-walk.json").read_text())
    for key in ("walk19", "walk100", "heatmap", "baselines", "smdp_q", "machine", "config", "durations"):
        assert key in doc
    assert 2 <= r["walk19"]["median_activations_noise_free"] <= 4  # calibration: ≈ 3
    assert 9 <= r["walk100"]["mean_activations"] <= 15  # calibration: ≈ 11, thesis optimum ≈ 12
    hm = r["heatmap"]["mean_activations"]
    assert min(hm[1][0], hm[0][1], hm[1][1]) > 1.5 * hm[0][0]  # noise costs activations
    b = r["baselines"]
    assert b["left_b0.5"]["success_rate"] == 0.0
    assert b["composed_eq10"]["mean_activations"] < b["uniform_random"]["mean_activations"]
    assert b["composed_eq10"]["mean_activations"] < b["right_b0.5"]["mean_activations"]
    assert r["smdp_q"]["episodes_to_match"] is not None and r["smdp_q"]["episodes_to_match"] > 50
    for png in ("random-walk-fig16.png", "random-walk-fig17.png", "random-walk-baselines.png"):
        assert (tmp_path / png).stat().st_size > 10_000
