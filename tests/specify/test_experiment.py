import json

import numpy as np

from skillweave.experiments import specifications as E
from skillweave.sweep import SweepBackend
from skillweave.tasks.specification_scenes import study as S


def test_tiny_reproduction_writes_every_key(tmp_path):
    cfg = E.Config(seeds=1, per_scene=(1, 2), variants=("classifier", "irl"), n_train_scenes=2, n_test_scenes=2,
                   model_steps=5, causal_steps=5, causal_z_per_scene=4, causal_permutations=50, interp_scenes=1,
                   interp_weights=(0.0, 1.0), rules_examples=(3,), edit_steps=3)
    E.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "specifications.json").read_text())
    # evaluation data seeds only: the main model's 20000 and Fig 28's 21000 (design: 0-2, 1000-1011)
    assert doc["seeds"]["roles"] == {"main_model": [20_000], "fig28": [21_000]}
    assert not set(doc["seeds"]["design"]) & set(doc["seeds"]["evaluation"]) and 1000 in doc["seeds"]["design"]
    assert doc["n_training_seeds"]["accuracy"] == 1 and doc["n_training_seeds"]["causal_model_fits"] == 3
    acc = doc["accuracy"]["classifier"]
    # lists are indexed by trajectories per scene 1…9; counts that were not run are null
    assert acc["per_scene"] == list(range(1, 10)) and len(acc["mean"]) == 9 and "q1" in doc["accuracy"]["irl"]
    assert acc["median"][:2] == acc["mean"][:2] and acc["mean"][2:] == [None] * 7  # one randomisation
    for t in ("careful", "normal", "aggressive"):  # editing success with its Wilson interval over the edits
        lo, hi = doc["editing"][f"{t}_wilson95"]
        assert doc["editing"]["n"][t] > 0 and lo <= doc["editing"][t] <= hi
    for t in ("careful", "normal", "aggressive"):
        assert t in doc["editing"]
        for o in ("none", "bowl", "plate", "cutlery", "glass"):
            assert o in doc["causal"]["p_valid"][t]
        for o in ("bowl", "plate", "cutlery", "glass"):
            assert isinstance(doc["causal"]["links"][t][o], bool)
            assert 0 < doc["causal"]["p_values"][t][o] <= 1
    assert doc["durations"]["causal_fits"] > 0  # Table 4 asks the mean of cfg.causal_fits fits
    after = doc["causal"]["after_queries"]  # the same analysis on the data extended by answered queries
    assert after["queries"]["n"] > 0 and set(after["links"]) == set(doc["causal"]["links"])
    assert isinstance(doc["targets"]["causal_recovered_after_queries"], bool)
    for p in ("user1", "user2", "user3"):
        for th in ("T_min", "R_1", "R_2"):
            r = doc["rules"][p][th]
            assert r["min"] <= r["true"] <= r["max"]
    for f in ("fig28_accuracy.png", "fig29_latent.png", "fig30_editing.png", "fig31_envelopes.png",
              "table4_causal.png", "table4_causal_after_queries.png", "fig4_interpolation.png",
              "fig31_costmap_path.png"):
        assert (tmp_path / f).exists()


def test_quick_keeps_target_counts_and_counts_are_independent():
    quick = E.make_config(True, None)
    assert quick.per_scene[0] == 1 and quick.per_scene[-1] == 9 and quick.seeds == 2
    assert E.make_config(False, 3).per_scene == tuple(range(1, 10))
    cfg = E.Config(n_train_scenes=2, n_test_scenes=2, model_steps=3, per_scene=(1, 2))
    both = E.accuracy_cell(E.FIG28_OFFSET, "classifier", cfg)["accuracy"]  # data cached by the tiny run
    cfg.per_scene = (2,)
    assert E.accuracy_cell(E.FIG28_OFFSET, "classifier", cfg)["accuracy"] == [both[1]]


def test_specification_model_beats_chance_on_held_out_paths():
    """Headline of Fig 28 at a small size: the full model, 60 steps on 4 training scenes per user type (9
    demonstrations each), classifies the demonstrations of 6 novel-item test scenes per type far above chance
    (the test labels are balanced: chance = the majority class, 0.5). 0.84 here; 0.78 / 0.86 on data seeds
    31000 / 41000; 0.86-0.88 at 100 steps."""
    cfg = E.Config(n_train_scenes=4, n_test_scenes=6, model_steps=60, per_scene=(9,))
    _, test = E.tabletop_data(E.FIG28_OFFSET, cfg)
    data = test.all()
    types = np.array(data.user_type)
    chance = np.mean([max(data.valid[types == t].mean(), 1 - data.valid[types == t].mean()) for t in E.TYPES])
    (acc,) = E.accuracy_cell(E.FIG28_OFFSET, "full", cfg)["accuracy"]
    assert chance <= 0.55 and acc > 0.7 and acc > chance + 0.15


def test_links_over_seeds_tiny(tmp_path):
    from skillweave.experiments import specification_links as L

    base = S.StudyConfig(n_train_scenes=2, n_test_scenes=2, model_steps=3, causal_steps=3, causal_z_per_scene=4,
                         causal_permutations=50, causal_fits=1)
    res = L.run(L.Config(seeds=2, base=base), tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "specification-links.json").read_text())
    assert doc["seeds"]["evaluation"] == [21_000, 21_001] and (tmp_path / "table4_links_over_seeds.png").exists()
    assert not set(doc["seeds"]["design"]) & {21_000, 21_001}
    for when in ("before", "after"):
        sm = res["summary"][when]
        assert sm["n_training_seeds"] == 2 and sm["recovered_rate"] == sm["recovered"] / 2
        for t in S.TYPES:
            for o in S.ITEMS:  # the fraction of data sets with a link, inside its Wilson interval over 2 sets
                lo, hi = sm["link_rate_wilson95"][t][o]
                assert lo <= sm["link_rate"][t][o] <= hi and hi - lo > 0.3
    # what the confound analysis and the queries rest on, on each data set: the simulated users' answers follow
    # their rules. A careful user rejects every isolating query (each passes an item) and every training path
    # near an item; a normal user never accepts a path near a glass; the normal and aggressive users accept some.
    for cell in res["per_seed"]:
        vf = cell["queries"]["valid_fraction"]
        assert vf["careful"] == 0.0 and vf["normal"] > 0.3 and vf["aggressive"] > 0.5
        n, frac = cell["near_item_valid"]["normal"]["glass"]
        assert frac is None or (n > 0 and frac == 0.0)
        assert all(f in (None, 0.0) for _, f in cell["near_item_valid"]["careful"].values())


def test_surrogate_fits_train_causal_steps_and_reuse_only_a_matching_first_fit():
    from skillweave.specify.model import SpecificationModel

    cfg = S.StudyConfig(n_train_scenes=2, n_test_scenes=1, model_steps=2, causal_steps=3, causal_fits=2)
    train, _ = S.tabletop_data(1000, cfg)
    first = SpecificationModel(S.model_config(0, "full", cfg)).fit(train.all())
    ens = S.fit_surrogate(train.all(), cfg, first=first)
    # the main model trained model_steps: Table 4's surrogate refits every member with causal_steps
    assert [m.cfg.steps for m in ens.models] == [3, 3] and all(m is not first for m in ens.models)
    assert [m.cfg.seed for m in ens.models] == [cfg.seed, cfg.seed + 100]
    cfg.causal_steps = 2
    assert S.fit_surrogate(train.all(), cfg, first=first).models[0] is first
