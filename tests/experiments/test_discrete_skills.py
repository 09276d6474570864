"""A small configuration of the discrete-skills reproduction: the same code path, its headline property."""

from __future__ import annotations

import json
from dataclasses import replace

from skillweave.experiments.discrete_skills import make_config, run
from skillweave.experiments.registry import get_experiment
from skillweave.sweep import SweepBackend


def test_discrete_skills_small(tmp_path):
    assert get_experiment("discrete-skills").NAME == "discrete-skills"
    # layouts 200_000+ are neither design nor evaluation seeds of the reproduction
    base = make_config(quick=True, seeds=10)
    # 120 rollout episodes, not fewer: from 80 the outcome models' decision agreement was 0.80 on one CPU
    # (AVX-512) and above 0.85 on another, a float-level difference; from 120 it is 0.93 (same test time)
    cfg = replace(base, families=("outcome", "retrieval"), collect_episodes=120, eval_seed0=200_000,
                  outcome=replace(base.outcome, epochs=150), gse=replace(base.gse, epochs=100), seeds_per_cell=10)
    r = run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "discrete-skills.json").read_text())
    for key in ("composed", "selection", "models", "n_train_demos", "seeds", "config", "durations", "machine"):
        assert key in doc
    assert doc["n_train_demos"] == 5
    assert not set(doc["seeds"]["design"]) & set(doc["seeds"]["evaluation"])
    assert len(doc["seeds"]["evaluation"]) == 10
    # the headline: outcome models learned from these activations compose the task on unseen layouts,
    # and choose what true futures would choose in most decisions
    assert r["composed"]["success_rate"] >= 0.9
    lo, hi = r["composed"]["wilson95"]
    assert lo <= r["composed"]["success_rate"] <= hi
    assert r["selection"]["decision_agreement"] >= 0.85
    assert r["models"]["retrieval"]["success_rate"] >= 0.8
    assert r["models"]["outcome+L2"]["success_rate"] >= 0.9  # the two-skill lookahead composes too
    # outcome models learned the one-step skills' binary jumps and that no skill here fails
    ps = r["selection"]["per_skill"]
    assert ps["pick_key"]["end_error"] < 0.1 < ps["pick_key"]["copy_last_error"]
    assert all(p["predicted_failure"] < 0.15 and p["observed_failure"] == 0 for p in ps.values())  # drop_key: ~20 runs
    assert r["gse"]["spearman_heldout"] > 0.85
    assert (tmp_path / "discrete-skills.png").stat().st_size > 10_000
