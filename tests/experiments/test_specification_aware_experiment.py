"""specification-aware on a small configuration: the specification cuts the careful user's violations at
(almost) no cost in task success."""

from dataclasses import replace

import numpy as np
import pytest

from skillweave.experiments import specification_aware as sa
from skillweave.experiments.registry import get_experiment
from skillweave.scoring.combine import SpecificationTerm
from skillweave.skills.guard import SpecificationGuard
from skillweave.tasks.tabletop import ROUTES

SMALL = replace(sa.make_config(quick=True), n_collect=12, spec_scenes=24, spec_steps=120, gse_epochs=60,
                eval_seeds=20, rule_scenes=6)


@pytest.fixture(scope="module")
def models():
    return sa.learn_models(SMALL)


_SUMMARIES: dict[tuple, dict] = {}


def _summary(models, user_type, **kw):
    """The evaluation summary of one mode; several tests read the same one, so it runs once per module."""
    key = (id(models), user_type, tuple(sorted(kw.items())))
    if key not in _SUMMARIES:
        composer, adapters = sa.make_composer(models, SMALL, user_type, **kw)
        _SUMMARIES[key] = sa.summarise(sa.run_episodes(composer, adapters, sa.evaluation_seeds(SMALL)), user_type)
    return _SUMMARIES[key]


@pytest.mark.slow
def test_specification_reduces_careful_violations_within_the_success_bound(models):
    base = _summary(models, "careful", guard=False, term=False)  # = without_spec, judged by the careful rule
    spec = _summary(models, "careful")
    assert base["violation_rate"] >= 0.2  # the unconstrained composer often passes near an item
    assert spec["violation_rate"] < base["violation_rate"] - 0.15
    assert spec["success_rate"] >= base["success_rate"] - 0.1


@pytest.mark.slow
def test_rule_envelope_is_a_hard_constraint_on_the_routes(models):
    assert isinstance(models["rules"]["aggressive"], dict)  # a length rule: Eq. 14 cannot express it
    composer, adapters = sa.make_composer(models, SMALL, "careful", rules=True)
    assert any(isinstance(a, sa.RuleValidity) for a in adapters) and len(adapters) == 3
    eps = sa.run_episodes(composer, adapters, sa.evaluation_seeds(SMALL))
    rv = next(a for a in adapters if isinstance(a, sa.RuleValidity))
    rv.set_scene(eps[0]["scene"])
    straight = np.linspace([0.08, 0.08], [0.92, 0.92], 20)[None]  # the diagonal, where the items lie
    assert rv.proba_paths(straight)[0] == 0.0
    ruled = sa.summarise(eps, "careful")
    assert ruled["violation_rate"] <= _summary(models, "careful")["violation_rate"]


@pytest.mark.slow
def test_aggressive_user_gets_short_routes(models):
    spec = _summary(models, "aggressive")
    assert spec["violation_rate"] == 0.0 and spec["success_rate"] == 1.0
    assert set(spec["routes"]) <= {"direct_route", "via_left", "via_right"}


def test_registered_and_seed_split_is_disjoint():
    assert get_experiment("specification-aware") is sa
    split = sa.seed_split(sa.make_config())
    assert not set(split.design) & set(split.evaluation)
    assert set(sa.make_config().design_seeds) == set(split.design)


@pytest.mark.slow
def test_with_spec_guards_only_the_routes_and_adds_the_term(models):
    composer, adapters = sa.make_composer(models, SMALL, "normal")
    guarded = {s.name for s in composer.skills if isinstance(s, SpecificationGuard)}
    assert guarded == set(ROUTES) and len(adapters) == 2
    assert any(isinstance(g, SpecificationTerm) for g, _ in composer.scorer.members)
    plain, none = sa.make_composer(models, SMALL)
    assert not none and len(plain.scorer.members) == 1
