"""Issue 17's evaluation protocol: every reproduction declares design and evaluation seeds, disjoint.

Only configs are built here (each module is imported, nothing is run)."""

from __future__ import annotations

import pytest

from skillweave.core.results import SeedSplit, quartiles, rate_with_interval, wilson_interval
from skillweave.core.validation import InvalidInputError
from skillweave.experiments.registry import EXPERIMENTS, get_experiment

OWNED_ELSEWHERE: set[str] = set()


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
@pytest.mark.parametrize("quick", [False, True])
def test_default_config_has_disjoint_design_and_evaluation_seeds(name, quick):
    module = get_experiment(name)
    if not hasattr(module, "seed_split"):
        if name in OWNED_ELSEWHERE:
            pytest.xfail(f"{name} does not declare its seed split yet (issue 17)")
        pytest.fail(f"{name} has no seed_split(config)")
    cfg = module.make_config(quick=quick, seeds=None)
    split = module.seed_split(cfg)
    assert isinstance(split, SeedSplit)
    assert split.design and split.evaluation, "both lists must be declared"
    assert not set(split.design) & set(split.evaluation)
    doc = split.to_json()
    assert doc["design"] == sorted(set(split.design)) and doc["evaluation"] == sorted(set(split.evaluation))
    assert doc.get("note"), "say what a seed is (environment seed, data seed, (data, start) pair)"
    if split.roles:
        assert {s for v in split.roles.values() for s in v} == set(split.evaluation)
    # the design seeds are declared in the config itself
    assert set(cfg.design_seeds) <= set(split.design)


@pytest.mark.parametrize("name", sorted(set(EXPERIMENTS) - OWNED_ELSEWHERE))
def test_seeds_option_keeps_the_split_disjoint(name):
    module = get_experiment(name)
    full = module.seed_split(module.make_config(quick=False, seeds=None))
    two = module.seed_split(module.make_config(quick=False, seeds=2))
    assert set(two.evaluation) <= set(full.evaluation)  # --seeds N takes the first N evaluation seeds
    assert not set(two.design) & set(two.evaluation)


def test_seed_split_refuses_overlap_and_empty_evaluation():
    with pytest.raises(InvalidInputError, match=r"overlap in \[3, 4\]"):
        SeedSplit((1, 2, 3, 4), (3, 4, 5))
    with pytest.raises(InvalidInputError, match="evaluation is empty"):
        SeedSplit((1,), ())
    assert SeedSplit((2, 1), (9, 7, 7), note="env seeds").to_json() == {
        "design": [1, 2], "evaluation": [7, 9], "note": "env seeds"}


def test_rate_and_quartile_helpers():
    r = rate_with_interval(12, 12)
    assert r["success_rate"] == 1.0 and r["success_rate_wilson95"] == list(wilson_interval(12, 12))
    assert 0.75 < r["success_rate_wilson95"][0] < 0.76
    assert rate_with_interval(0, 0, "x") == {"x": None, "x_wilson95": None}
    q = quartiles([[0.0, 1.0], [1.0, 2.0], [2.0, 3.0]])
    assert q == {"q1": [0.5, 1.5], "median": [1.0, 2.0], "q3": [1.5, 2.5]}


def test_evaluating_on_design_seeds_is_refused_before_any_work(tmp_path):
    from dataclasses import replace

    from skillweave.experiments import lfii_navigation, random_walk
    from skillweave.sweep import SweepBackend

    old = replace(random_walk.make_config(False, None), seed=0)  # the pre-issue-17 default seeds
    with pytest.raises(InvalidInputError, match="overlap"):
        random_walk.run(old, tmp_path, SweepBackend(workers=1, progress=False))
    with pytest.raises(InvalidInputError, match="overlap"):
        lfii_navigation.run(replace(lfii_navigation.make_config(False, None), seed_offset=1000), tmp_path,
                            SweepBackend(workers=1, progress=False))
    assert not any(tmp_path.iterdir())  # nothing was written
    comparison = replace(old, design_seeds=())  # an explicit comparison run on the old seeds
    assert random_walk.seed_split(comparison).roles["walk19"][:2] == [0, 1]
