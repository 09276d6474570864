import json

from skillweave.experiments import specifications as E
from skillweave.sweep import SweepBackend


def test_tiny_reproduction_writes_every_key(tmp_path):
    cfg = E.Config(seeds=1, per_scene=(1, 2), variants=("classifier", "irl"), n_train_scenes=2, n_test_scenes=2,
                   model_steps=5, causal_steps=5, causal_z_per_scene=4, causal_permutations=50, interp_scenes=1,
                   interp_weights=(0.0, 1.0), rules_examples=(3,), edit_steps=3)
    E.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "specifications.json").read_text())
    acc = doc["accuracy"]["classifier"]
    # lists are indexed by trajectories per scene 1…9; counts that were not run are null
    assert acc["per_scene"] == list(range(1, 10)) and len(acc["mean"]) == 9 and "q1" in doc["accuracy"]["irl"]
    assert all(0 <= x <= 1 for x in acc["mean"][:2]) and acc["mean"][2:] == [None] * 7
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
    both = E.accuracy_cell(1000, "classifier", cfg)["accuracy"]
    cfg.per_scene = (2,)
    assert E.accuracy_cell(1000, "classifier", cfg)["accuracy"] == [both[1]]


def test_links_over_seeds_tiny(tmp_path):
    from skillweave.experiments import specification_links as L

    base = E.Config(seeds=1, n_train_scenes=2, n_test_scenes=2, model_steps=3, causal_steps=3, causal_z_per_scene=4,
                    causal_permutations=50, causal_fits=1)
    res = L.run(L.Config(seeds=2, base=base), tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "specification-links.json").read_text())
    assert doc["seeds"] == [1000, 1001] and (tmp_path / "table4_links_over_seeds.png").exists()
    for when in ("before", "after"):
        rate = res["summary"][when]["link_rate"]
        assert all(0 <= rate[t][o] <= 1 for t in E.TYPES for o in E.ITEMS)
    n, frac = res["per_seed"][0]["near_item_valid"]["normal"]["glass"]
    assert frac is None or (n > 0 and frac == 0.0)  # a path near a glass is never valid for a normal user


def test_surrogate_fits_train_causal_steps_and_reuse_only_a_matching_first_fit():
    from skillweave.specify.model import SpecificationModel

    cfg = E.Config(n_train_scenes=2, n_test_scenes=1, model_steps=2, causal_steps=3, causal_fits=2)
    train, _ = E.tabletop_data(1000, cfg)
    first = SpecificationModel(E.model_config(0, "full", cfg)).fit(train.all())
    ens = E.fit_surrogate(train.all(), cfg, first=first)
    # the main model trained model_steps: Table 4's surrogate refits every member with causal_steps
    assert [m.cfg.steps for m in ens.models] == [3, 3] and all(m is not first for m in ens.models)
    assert [m.cfg.seed for m in ens.models] == [0, 100]
    cfg.causal_steps = 2
    assert E.fit_surrogate(train.all(), cfg, first=first).models[0] is first
