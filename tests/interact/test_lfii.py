import json
from dataclasses import replace

import numpy as np

from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.experiments import lfii_navigation as exp
from skillweave.interact.demonstrators import ExpertDemonstrator
from skillweave.interact.interventions import InterventionConfig, Strategy
from skillweave.interact.lfii import LfiiConfig, run_lfii, training_set
from skillweave.interact.nodes import NodeConfig
from skillweave.interact.policy import GPPolicyConfig
from skillweave.sweep import SweepBackend

MAPS = exp.MAPS


def _run(strategy, n_demos=4, seed=0):
    task = NavigationTask()
    cfg = LfiiConfig(
        strategy=strategy,
        n_initial=2,
        n_demos=n_demos,
        intervention=InterventionConfig(window=10, threshold=0.02, magnitude=1.0, gain=0.25),
        nodes=NodeConfig(stride=3),
        policy=GPPolicyConfig(context_dims=1),
    )
    return run_lfii(Navigation2DEnv(task), ExpertDemonstrator(task.targets), MAPS, cfg, np.random.default_rng(seed))


def test_algorithm1_lfii_intervenes_excludes_d_i_and_demonstrator_recovers():
    res = _run(Strategy.CONDITIONAL_LFII)
    assert len(res.demos) == 4
    assert not any(d.intervened.any() for d in res.demos[:2])  # initial demonstrations are plain
    pushed = sum(int(d.intervened.sum()) for d in res.demos[2:])
    assert pushed > 0
    assert all(d.success for d in res.demos)  # the demonstrator keeps pursuing its target after a push
    x, _y = training_set(res.demos, MAPS)
    assert x.shape[0] == sum(len(d) for d in res.demos) - pushed  # D \ D_I
    assert res.policy.n_train == x.shape[0]
    assert res.nodes.n_demos == 4
    assert all(n.points.shape[0] == 4 for n in res.nodes.nodes)
    # Intervened steps differ from the demonstrator's command; the others are the command.
    d = res.demos[2]
    assert np.allclose(d.executed[~d.intervened], d.demo_actions[~d.intervened])
    assert not np.allclose(d.executed[d.intervened], d.demo_actions[d.intervened])


def test_none_has_no_interventions_and_same_seed_same_initial_demos():
    a, b = _run(Strategy.NONE), _run(Strategy.CONDITIONAL_RANDOM)
    assert not any(d.intervened.any() for d in a.demos)
    np.testing.assert_array_equal(a.demos[0].observations, b.demos[0].observations)


def test_reproduction_writes_tables_and_salience(tmp_path):
    cfg = replace(
        exp.make_config(quick=True, seeds=1),
        lfii=replace(exp.make_config(True, None).lfii, n_demos=4),
        eval_starts=20,
        n_candidates=2000,
        rollout_horizon=200,
    )
    results = exp.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "lfii-navigation.json").read_text())
    assert doc["seeds"]["evaluation"] == [20_000] and not set(doc["seeds"]["design"]) & {20_000}
    assert doc["n_training_seeds"] == 1
    for s in ("none", "random_eps", "conditional_random", "conditional_lfii"):
        assert len(doc["table8"][s]) == 4 and len(doc["table9"][s]) == 4
        for rate, (lo, hi) in zip(doc["table8"][s], doc["table8_wilson95"][s]):
            assert lo <= rate <= hi and hi - lo > 0.1  # 20 starts per region: a wide interval
        assert doc["table9_quartiles"][s]["median"] == doc["table9"][s]  # one seed
        kb = doc["keyboard"]  # issue 19: the keyboard demonstrator's tables beside the expert's, same seeds
        assert len(kb["table8"][s]) == 4 and len(kb["table9"][s]) == 4 and len(kb["table8_wilson95"][s]) == 4
        assert (tmp_path / f"lfii-navigation_demo_keyboard_{s}.mp4").stat().st_size > 1000
    assert doc["demonstrator"] == "expert" and "salience" not in doc["keyboard"]["per_strategy"]["conditional_lfii"]
    assert {c["demonstrator"] for c in doc["cells"]} == {"expert", "keyboard"}
    # headline (Table 9): conditional LfII's interventions make nodes that cover the target regions 1-3, which
    # plain demonstrations (none, random ε) leave uncovered (IoU ≈ 0.01-0.05 at this size; LfII 0.2-0.45 on
    # seeds 20000-20002 and 30000)
    t9 = {s: np.mean(doc["table9"][s][1:]) for s in doc["table9"]}
    assert t9["conditional_lfii"] > 0.15 and t9["conditional_lfii"] > 3 * max(t9["none"], t9["random_eps"])
    # salience option 2 on LfII's nodes keeps every target region from at most a quarter of the nodes
    sal = doc["salience"]["option2"]
    assert sal["strategy"] == "conditional_lfii" and sal["true_regions_kept"] == 4
    assert sal["candidates_after"] <= 0.25 * sal["candidates_before"]
    opt1 = doc["salience"]["option1"]
    assert opt1["candidates_after"] <= opt1["candidates_before"]
    assert (tmp_path / "lfii-navigation_fig35.png").exists() and (tmp_path / "lfii-navigation_fig36.png").exists()
    assert results["table9"]["none"] == doc["table9"]["none"]
