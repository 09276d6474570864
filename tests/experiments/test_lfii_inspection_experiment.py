"""A tiny configuration of the lfii-inspection reproduction: the real loop, VAE, Q&A and tables, small."""

import json
from dataclasses import replace

from skillweave.experiments import lfii_inspection as exp
from skillweave.representation import ImageVAEConfig
from skillweave.sweep import SweepBackend


def test_tiny_run_writes_table10_qa_seeds_and_figures(tmp_path):
    base = exp.make_config(quick=True, seeds=1)
    cfg = replace(
        base,
        strategies=("none", "conditional_lfii"),
        lfii=replace(base.lfii, n_demos=3, max_steps=10),
        vae=ImageVAEConfig(widths=(4, 8, 16, 32), latent_dim=16),
        maps=replace(base.maps, initial_epochs=1, finetune_frames=16),
        rollouts=2,
        rollout_steps=8,
    )
    exp.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "lfii-inspection.json").read_text())
    for key in ("table10", "table10_moving"):
        for s in cfg.strategies:
            for k in range(1, 5):
                cell = doc[key][s][f"part{k}"]
                assert cell["mean"] >= 0 and cell["std"] >= 0
                lo, hi = cell["inspected_rate_wilson95"]
                assert lo <= cell["inspected_rate"] <= hi
    assert {"questions", "nodes", "parts_covered"} <= set(doc["qa"])
    assert 1 <= doc["qa"]["questions"] <= doc["qa"]["nodes"]
    assert doc["seeds"]["evaluation"] == [exp.EVALUATION_OFFSET]
    assert not set(doc["seeds"]["design"]) & set(doc["seeds"]["evaluation"])
    assert doc["vae"]["images_per_s"] > 0 and doc["vae"]["first_fit_s"] > 0
    assert doc["thesis"]["table10"]["conditional_lfii"][1] == [0.039, 0.022]
    assert set(doc["targets_met"]) >= {"qa_covers_every_part", "qa_fewer_questions_than_nodes"}
    assert all((tmp_path / f"lfii-inspection_fig{n}.png").is_file() for n in (36, 38))
    # the last conditional-LfII demonstration of each variant is filmed, its pushes marked
    assert [v["variant"] for v in doc["videos"]] == ["static", "moving"]
    for v in doc["videos"]:
        assert (tmp_path / v["video"]).stat().st_size > 1000 and (tmp_path / v["strip"]).is_file()
        assert v["frames"] >= 2 and 0 <= v["pushed_frames"] < v["frames"]
    # every cell ran 3 demonstrations, the first 2 shared (the first VAE fit too)
    cells = doc["cells"]
    assert len(cells) == 4 and all(len(c["vae"]) == 2 for c in cells)
