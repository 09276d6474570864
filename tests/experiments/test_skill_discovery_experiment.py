"""The skill-discovery reproduction on a small configuration: the discovered library reaches the goal and has
about as many skills as the task has sub-goals; the JSON names the checks read."""

from __future__ import annotations

import json
from dataclasses import replace

from skillweave.experiments import skill_discovery as sd
from skillweave.experiments.registry import get_experiment
from skillweave.sweep import SweepBackend


def test_discovered_library_reaches_the_goal(tmp_path):
    assert get_experiment("skill-discovery") is sd
    cfg = replace(sd.make_config(quick=True, seeds=10), n_libraries=1, n_collect=10, gse_epochs=40,
                  avoidance_candidates=2000)
    sd.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    r = json.loads((tmp_path / "skill-discovery.json").read_text())
    assert (tmp_path / "skill-discovery.png").exists()
    assert r["true_subgoals"] == 4
    assert abs(r["discovered"]["n_skills"] - r["true_subgoals"]) <= 1
    assert r["discovered"]["success_rate"] >= 0.8
    assert r["hand_built"]["success_rate"] >= 0.9
    assert r["discovered_avoidance"]["n"] == 10 and r["discovered_avoidance"]["n_skills"] >= 1
    lo, hi = r["discovered"]["wilson_95"]
    assert lo <= r["discovered"]["success_rate"] <= hi
    assert r["seeds"]["evaluation"] and not set(r["seeds"]["design"]) & set(r["seeds"]["evaluation"])
