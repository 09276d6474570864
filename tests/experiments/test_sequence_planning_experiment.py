"""The sequence-planning reproduction on a tiny configuration: the JSON names the checks read."""

from __future__ import annotations

import json
from dataclasses import replace

from skillweave.experiments import sequence_planning as sp
from skillweave.experiments.registry import get_experiment
from skillweave.sweep import SweepBackend


def test_sequence_planning_writes_the_named_results(tmp_path):
    assert get_experiment("sequence-planning") is sp
    cfg = replace(sp.make_config(quick=True, seeds=3), depths=(1, 3), timing_repeats=1, cooldown_sweep=(8,),
                  exhaustive_depths=(), keydoor_eval_seeds=3)
    sp.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    r = json.loads((tmp_path / "sequence-planning.json").read_text())
    assert (tmp_path / "sequence-planning.png").exists()
    assert r["greedy"]["success_rate"] == 0.0 and r["planner"]["success_rate"] == 1.0
    lo, hi = r["planner"]["wilson_95"]
    assert lo < 1.0 <= hi + 1e-12
    assert set(r["planner"]["decision_ms"]) == {"1", "3"} and r["planner"]["nodes"]["3"] > r["planner"]["nodes"]["1"]
    w = r["wasted_activations"]
    for sel in ("greedy", "planner"):
        for arm in ("with_progress", "without_progress", "stall_cooldown"):
            assert set(w[sel][arm]) == {"detour", "keydoor"}
            assert r["progress_aware"][sel]["keydoor"][arm]["n"] == 3
    assert w["greedy"]["without_progress"]["detour"] > w["planner"]["without_progress"]["detour"]
    assert w["greedy"]["with_progress"]["detour"] < w["greedy"]["without_progress"]["detour"]
    design = set(r["seeds"]["design"])
    assert r["seeds"]["evaluation"] and not design & set(r["seeds"]["evaluation"])
    assert set(r["seeds"]["keydoor_evaluation"]) <= set(r["seeds"]["evaluation"])
