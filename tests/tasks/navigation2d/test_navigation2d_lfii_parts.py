"""The 2-D navigation task's LfII parts: the tabulated policy and its counterfactual rollouts (salience option 1),
the region measurements, the hand-built library and the figures, on a GP policy fitted to expert demonstrations."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from skillweave.compose import run_activation
from skillweave.core.validation import InvalidInputError
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.interventions import InterventionController, Strategy
from skillweave.interact.lfii import record_demonstration, training_set
from skillweave.interact.policy import GPPolicy
from skillweave.tasks.navigation2d import MAPS, lfii_config
from skillweave.tasks.navigation2d.avoidance import GridPolicy, NavAvoidanceSimulator
from skillweave.tasks.navigation2d.evaluation import (
    demonstration_record,
    evaluate_regions,
    make_demonstrator,
    region_kept,
)
from skillweave.tasks.navigation2d.figures import demonstrations_figure, salience_figure
from skillweave.tasks.navigation2d.skills import NavigationEncoder, hand_built_library

TASK = NavigationTask()


@pytest.fixture(scope="module")
def demos_and_policy():
    """Three expert demonstrations (no interventions) and π fitted on them, as Algorithm 1 does."""
    cfg = lfii_config()
    env = Navigation2DEnv(TASK, max_steps=cfg.max_steps)
    rng = np.random.default_rng(0)
    policy = GPPolicy(cfg.policy)
    plain = InterventionController(Strategy.NONE, cfg.intervention, rng)
    demos = [record_demonstration(env, make_demonstrator("expert", TASK), policy, MAPS, plain, rng, s, cfg.max_steps)
             for s in (1, 2, 3)]
    policy.fit(*training_set(demos, MAPS))
    return demos, policy


def test_unknown_demonstrator_is_named():
    with pytest.raises(InvalidInputError, match="demonstrator must be one of"):
        make_demonstrator("telepathy", TASK)
    assert make_demonstrator("keyboard", TASK).act(np.zeros(3), np.random.default_rng(0)).shape == (2,)


def test_grid_policy_equals_pi_on_its_nodes_and_interpolates_between(demos_and_policy):
    _, policy = demos_and_policy
    grid = GridPolicy(policy, TASK, step=0.25)
    assert grid.table.shape == (TASK.n_targets, len(grid.xs), len(grid.ys), 2)
    assert grid.ys[0] == -3.0 and grid.ys[-1] >= 3.0  # stops past |y| = 2.5, where π has no data
    nodes = np.array([[grid.xs[4], grid.ys[10]], [grid.xs[20], grid.ys[13]]])
    phase = np.array([0, 2])
    want = policy.predict(np.column_stack([nodes, phase]))
    np.testing.assert_allclose(grid(nodes, phase), want, atol=1e-9)
    mid = (nodes + 0.125)[:1]  # the centre of a cell: the mean of its four corners
    corners = np.array([[grid.xs[i], grid.ys[j]] for i in (4, 5) for j in (10, 11)])
    np.testing.assert_allclose(grid(mid, phase[:1])[0], grid(corners, np.zeros(4, int)).mean(0), atol=1e-9)


def test_counterfactual_rollouts_pass_the_targets_and_pushes_move_them(demos_and_policy):
    _, policy = demos_and_policy
    cfg = lfii_config()
    grid = GridPolicy(policy, TASK, step=0.25)
    sim = NavAvoidanceSimulator(grid, TASK, cfg.intervention, horizon=300, push_until=1)
    quiet = NavAvoidanceSimulator(grid, TASK, cfg.intervention, horizon=300, push_until=10**6)  # no push in 300
    d_quiet, ok_quiet = quiet.rollout(100, TASK.targets, np.random.default_rng(1))
    d, ok = sim.rollout(100, TASK.targets, np.random.default_rng(1))
    assert d.shape == (100, TASK.n_targets) and ok.shape == (100,)
    assert ok_quiet.mean() > 0.5  # unpushed, π (three demonstrations) mostly does what the expert did
    assert (d_quiet[ok_quiet] <= TASK.radius).all()  # a finished rollout entered every target's disc
    assert d[:, 0].mean() > d_quiet[:, 0].mean()  # a push at the start pulls the rollouts off the first target


def test_region_starts_and_kept_regions(demos_and_policy):
    _, policy = demos_and_policy
    rates = evaluate_regions(policy, TASK, 20, 80, np.random.default_rng(0))
    assert len(rates) == TASK.n_targets and all(0.0 <= r <= 1.0 for r in rates) and max(rates) > 0.5
    centers = np.array([TASK.targets[0], TASK.targets[1] + [0.0, 3.0]])
    kept = region_kept(centers, np.array([0.1, 0.1]), np.array([True, True]), TASK)
    assert kept == [True] + [False] * (TASK.n_targets - 1)
    assert region_kept(centers, np.array([0.1, 0.1]), np.array([False, True]), TASK) == [False] * TASK.n_targets


def test_hand_built_library_visits_the_targets_in_turn():
    env = Navigation2DEnv(TASK, max_steps=2000)
    enc, rng = NavigationEncoder(), np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    library = hand_built_library(TASK)
    assert [s.name for s in library] == [f"go_to_target{k}" for k in range(TASK.n_targets)]
    for k, skill in enumerate(library):
        state = enc.encode(obs)
        assert [s.can_start(state) for s in library].count(True) == 1 and skill.can_start(state)
        assert skill.termination(state) == 0.0
        obs, *_ = run_activation(skill, env, obs, rng, 500)
        assert enc.encode(obs)[2] == k + 1 and skill.termination(enc.encode(obs)) == 1.0
    assert np.abs(library[0].act(np.array([0.0, 0.0, 0.0]))).max() <= 0.1 + 1e-12  # a step is at most 0.1


def test_figures_draw_every_strategy(demos_and_policy, tmp_path):
    demos, _ = demos_and_policy
    centers = np.array(TASK.targets, float)
    fg = {"centers": centers.tolist(), "radii": [0.3] * len(centers), "adjacency": [[0, 1], [1, 2]],
          "demos": [{"xy": d.observations[:, :2].tolist(), "intervened": d.intervened.tolist()} for d in demos]}
    firsts = {"none": {"figure": fg},
              "conditional_lfii": {"figure": fg, "salience": {"option1": {"salient": [True] * len(centers)},
                                                              "option2": {"salient": [False] * len(centers)}}}}
    for fn, name in ((salience_figure, "salience.png"), (demonstrations_figure, "demos.png")):
        path = fn(firsts, tmp_path / name)
        with Image.open(path) as im:
            assert im.width > 2 * 4.2 * 100 and im.height > 3.5 * 100  # two strategy columns at dpi 110
    rec = demonstration_record(demos[0])
    assert len(rec["observations"]) == len(rec["commands"]) + 1 and not any(rec["intervened"])
