"""A small configuration of the random-walk reproduction: same code path, real targets."""

from __future__ import annotations

import json
from dataclasses import replace

from skillweave.experiments.random_walk import make_config, run
from skillweave.sweep import SweepBackend


def test_random_walk_reproduction_small(tmp_path):
    cfg = replace(make_config(quick=True, seeds=12), grid=(0.0, 0.5))
    # in-process: that the process pool gives the same cells is tests/test_sweep.py's check (on this experiment's
    # cells); two pool workers would import the library again in two fresh interpreters
    r = run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "random-walk.json").read_text())
    for key in ("walk19", "walk100", "heatmap", "baselines", "smdp_q", "machine", "config", "durations"):
        assert key in doc
    # evaluation seeds only, disjoint from the design seeds, and they are the seeds that ran
    seeds = doc["seeds"]
    assert not set(seeds["design"]) & set(seeds["evaluation"])
    assert seeds["roles"]["walk19"] == list(range(20_000, 20_012)) and doc["walk19"]["fig16_seed"] == 20_000
    assert set(seeds["roles"]["baselines"]) <= set(seeds["evaluation"])
    b = r["baselines"]
    # headline (§3.5.1): the Eq. 10 composer reaches the goal on every seed, in fewer activations than
    # uniform-random selection of the same five controllers and than any single controller but π1
    assert b["composed_eq10"]["success_rate"] == 1.0 and b["composed_eq10"]["n_seeds"] == 12
    assert b["composed_eq10"]["mean_activations"] < 0.5 * b["uniform_random"]["mean_activations"]
    for name, v in b.items():
        if name not in ("composed_eq10", "right_b0.9"):
            assert b["composed_eq10"]["mean_activations"] < v["mean_activations"], name
    lo, hi = b["composed_eq10"]["success_rate_wilson95"]
    assert 0.7 < lo < hi == 1.0  # 12 of 12: the 95% Wilson interval [0.76, 1]
    assert b["left_b0.5"]["success_rate"] == 0.0 and b["left_b0.5"]["success_rate_wilson95"][1] < 0.3
    assert r["walk19"]["success_rate"] == 1.0 and r["walk19"]["n_training_seeds"] == 0
    assert 2 <= r["walk19"]["median_activations_noise_free"] <= 4  # calibration: ≈ 3
    assert 9 <= r["walk100"]["mean_activations"] <= 15  # calibration: ≈ 11, thesis optimum ≈ 12
    hm = r["heatmap"]["mean_activations"]
    assert min(hm[1][0], hm[0][1], hm[1][1]) > 1.5 * hm[0][0]  # noise costs activations
    # SMDP Q-learning over the same options needs many training episodes to plan what Eq. 10 plans at once
    assert r["smdp_q"]["episodes_to_match"] is not None and r["smdp_q"]["episodes_to_match"] > 50
    assert r["smdp_q"]["n_training_seeds"] == 3
    for png in ("random-walk-fig16.png", "random-walk-fig17.png", "random-walk-baselines.png"):
        assert (tmp_path / png).stat().st_size > 10_000
