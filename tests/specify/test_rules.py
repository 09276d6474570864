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


def _tabletop(user_type: str, n_scenes: int = 5, seed: int = 3):
    from skillweave.specify.tabletop import make_split

    split = make_split(np.random.default_rng(seed), n_scenes, 8, "train", (user_type,))
    trs = [t for ts in split.trajectories for t in ts]
    scenes = [split.scenes[i] for i, ts in enumerate(split.trajectories) for _ in ts]
    return trs, scenes, np.concatenate(split.valid)


def test_tabletop_envelopes_recover_the_user_types_clearance_rules():
    from skillweave.specify.rules import RuleValidity, fit_scene_rules, type_distances
    from skillweave.specify.scenes import ITEM_TYPES

    glass = f"R_{ITEM_TYPES.index('glass') + 1}"
    careful = fit_scene_rules(*_tabletop("careful"))
    lo, hi = careful.bounds["T_min"]  # true rule: clearance 0.04 from every item = 41 units (distances + 1)
    assert lo <= 41 <= hi
    normal = fit_scene_rules(*_tabletop("normal"))  # only glasses matter: touching other items is allowed
    assert normal.bounds["T_min"] == (0, 0) and normal.bounds[glass][0] <= 41 <= normal.bounds[glass][1]
    with pytest.raises(InfeasibleRulesError):  # a path-length rule is outside Eq. 14
        fit_scene_rules(*_tabletop("aggressive"))
    trs, scenes, valid = _tabletop("careful", 2, seed=11)
    assert type_distances(trs[0], scenes[0], nearest=True).shape == (1, len(ITEM_TYPES))
    rv = RuleValidity(careful, point="mid")
    agree = []
    for t, s, v in zip(trs, scenes, valid):  # held-out scenes: the mid-envelope rule judges as the user does
        rv.set_scene(s)
        agree.append(rv.proba_paths(np.asarray(t)[None])[0] == float(v))
    assert np.mean(agree) >= 0.9
    strict = RuleValidity(careful, point="upper")
    assert strict.t_min >= rv.t_min and (strict.radii >= rv.radii).all()
