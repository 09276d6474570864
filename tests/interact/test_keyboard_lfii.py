"""The keyboard fix (docs/interact.md, "A person at a keyboard"): the trigger's threshold is never below
1.5× π's fit floor, so a quantised demonstrator gets interventions and its Table 8 no longer reverses."""

from dataclasses import replace

import numpy as np
import pytest

from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.interventions import InterventionConfig, InterventionController, Strategy, fit_floor
from skillweave.interact.lfii import run_lfii, training_set
from skillweave.interact.policy import GPPolicy
from skillweave.tasks.navigation2d import MAPS, lfii_config
from skillweave.tasks.navigation2d.evaluation import evaluate_regions, make_demonstrator

TASK = NavigationTask()


def _run(demonstrator, strategy=Strategy.CONDITIONAL_LFII, floor_factor=1.5, n_demos=5, seed=0):
    cfg = replace(lfii_config(n_demos=n_demos), strategy=strategy)
    cfg = replace(cfg, intervention=replace(cfg.intervention, floor_factor=floor_factor))
    env = Navigation2DEnv(TASK)
    return run_lfii(env, make_demonstrator(demonstrator, TASK), MAPS, cfg, np.random.default_rng(seed))


def _n_interventions(res):
    return sum(int(np.sum(np.diff(d.intervened.astype(int), prepend=0) == 1)) for d in res.demos)


def test_threshold_is_e_r_or_the_scaled_fit_floor():
    cfg = InterventionConfig(window=3, threshold=0.02, floor_factor=1.5)
    c = InterventionController(Strategy.CONDITIONAL_LFII, cfg, np.random.default_rng(0))
    pi, demo = np.array([1.0, 0.0]), np.array([np.cos(0.25), np.sin(0.25)])  # 1 − cos 0.25 ≈ 0.031
    for _ in range(3):
        _, pushed = c.step(pi, demo)
    assert not pushed and c.threshold == 0.02  # no floor yet: e_r; 0.031 > e_r, no push
    c.fit_floor = 0.025
    assert c.threshold == pytest.approx(0.0375)
    _, pushed = c.step(pi, demo)
    assert pushed  # as well aligned as π can be with this demonstrator: the robot intervenes
    with pytest.raises(Exception, match="floor_factor"):
        InterventionConfig(floor_factor=-1.0)


def test_keyboard_fit_floor_exceeds_e_r_but_the_experts_does_not():
    """π disagrees with a keyboard's 45° steps even where it was trained; with the expert's heading noise
    hardly at all — so the expert keeps e_r (bit-identical demonstrations) and the keyboard's threshold rises."""
    e_r = lfii_config().intervention.threshold
    for demonstrator, seed in (("keyboard", 0), ("keyboard", 2), ("expert", 0)):
        res = _run(demonstrator, Strategy.NONE, n_demos=2, seed=seed)
        x, y = training_set(res.demos, MAPS)
        floor = fit_floor(GPPolicy(lfii_config().policy).fit(x, y).predict(x), y)
        if demonstrator == "keyboard":
            assert 1.5 * floor > e_r
        else:
            assert 1.5 * floor < 0.5 * e_r
    a, b = _run("expert"), _run("expert", floor_factor=0.0)
    for da, db in zip(a.demos, b.demos):
        np.testing.assert_array_equal(da.observations, db.observations)


def test_keyboard_lfii_table8_no_longer_reverses():
    """Seed 0 (a design seed): with e_r absolute the keyboard gets few pushes and π fails from many region
    starts (the reversal of docs/interact.md); with the floor it is at least as good as no interventions."""
    def table8(res):
        return np.array(evaluate_regions(res.policy, TASK, 50, 60, np.random.default_rng(10_000)))

    none = _run("keyboard", Strategy.NONE, n_demos=12)
    absolute = _run("keyboard", floor_factor=0.0, n_demos=12)
    fixed = _run("keyboard", n_demos=12)
    assert _n_interventions(fixed) > 2 * _n_interventions(absolute)
    assert table8(absolute)[1:].mean() < table8(none)[1:].mean() - 0.05
    assert np.all(table8(fixed) >= table8(none) - 0.02)
