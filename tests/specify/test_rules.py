import numpy as np
import pytest

from skillweave.specify.rules import (
    InfeasibleRulesError,
    RuleFitter,
    cost_map,
    distances,
    is_valid,
    penalty,
    plan_path,
)
from skillweave.specify.workbench import DRILL_GOAL, DRILL_START, OBJECTS, PARTICIPANTS, demonstrations


def test_penalty_reads_eq14():
    d = np.array([[50, 200], [40, 200], [100, 95]])
    assert penalty(d, 30, np.array([60, 90])) == 50 + 40
    assert penalty(d, 30, np.array([100, 100])) == 50 + 40 + 100 + 95
    assert penalty(d, 45, np.array([60, 90])) == float("inf")
    assert is_valid(d, 30, np.array([60, 90]), 91) and not is_valid(d, 30, np.array([60, 90]), 90)


def test_true_thresholds_inside_envelope_which_narrows():
    rng = np.random.default_rng(0)
    p = PARTICIPANTS[0]
    trs, v = demonstrations(p, 20, 20, rng)
    d = distances(trs, OBJECTS)
    small = RuleFitter(d[:3] + d[20:23], np.r_[v[:3], v[20:23]], p.f_max).envelope()
    full = RuleFitter(d, v, p.f_max).envelope()
    for name, true in p.truth().items():
        lo, hi = full.bounds[name]
        assert lo <= true <= hi
        assert hi - lo <= small.bounds[name][1] - small.bounds[name][0]
    assert full.lt_min["T_min"] >= 0 and len(full.solve_times_s) == 9


def test_infeasible_examples_are_named():
    rng = np.random.default_rng(1)
    p = PARTICIPANTS[1]
    trs, v = demonstrations(p, 4, 4, rng)
    d = distances(trs, OBJECTS)
    d.append(d[0].copy())  # the same path labelled invalid contradicts example 0
    labels = np.r_[v, False]
    with pytest.raises(InfeasibleRulesError, match="conflict") as err:
        RuleFitter(d, labels, p.f_max).check()
    assert 8 in err.value.conflict


def test_cost_map_path_respects_t_min():
    cmap = cost_map((300, 400), OBJECTS, 40, np.array([90, 110]))
    path = plan_path(cmap, tuple(DRILL_START.astype(int)), tuple(DRILL_GOAL.astype(int)))
    assert np.allclose(path[0], DRILL_START) and np.allclose(path[-1], DRILL_GOAL)
    assert np.linalg.norm(path[:, None] - OBJECTS[None], axis=-1).min() > 40
