import json
from dataclasses import replace

import numpy as np
import torch

from skillweave.experiments import learned_composition as lc
from skillweave.sweep import SweepBackend

torch.set_num_threads(1)


def test_small_run_composes_what_no_single_skill_does(tmp_path):
    """The learned models at a small size (2-10 epochs, 40 insertion demos, 10 insertion rollouts) still
    compose: on 8 evaluation seeds the composed library succeeds where no single skill can, with 95% Wilson
    intervals that do not overlap (6/8 composed on seeds 200000-200007 and on 300000-300007; every single skill
    0/8), and more often than sequencing planner and DMP alone (3/8 and 1/8 there)."""
    base = lc.Config()
    cfg = replace(
        lc.make_config(quick=True, seeds=8),
        n_bc_demos=40,
        n_dmp_demos=4,
        rollouts_per_skill=4,
        insert_rollouts=10,
        vae_max_frames=200,
        seeds_per_cell=8,
        nstep=3,
        vae=replace(base.vae, epochs=2),
        policy=replace(base.policy, epochs=10),
        dynamics=replace(base.dynamics, epochs=5),
        gse=replace(base.gse, epochs=10),
        gse_image=replace(base.gse_image, epochs=3),
        random_walk=replace(base.random_walk, seeds=2, rollouts_per_skill=10, dynamics_epochs=3),
    )
    r = lc.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "learned-composition.json").read_text())
    seeds = doc["seeds"]
    assert seeds["roles"]["composition"] == list(range(200_000, 200_008))
    assert not set(seeds["design"]) & set(seeds["evaluation"])
    assert {100_000, 20_000, 70_000} <= set(seeds["design"])  # old evaluation seeds and training resets
    comp = doc["composed"]
    assert comp["n_seeds"] == 8 and comp["n_training_seeds"] == 1
    lo, _ = comp["success_rate_wilson95"]
    assert comp["success_rate"] >= 0.5
    assert set(doc["single_skill"]) == set(lc.SKILL_NAMES)
    for name, single in doc["single_skill"].items():
        assert single["success_rate"] < comp["success_rate"], name
        assert single["success_rate_wilson95"][1] < lo, name  # the intervals do not overlap
    assert comp["success_rate"] > doc["baselines"]["planner_dmp_sequence"]["success_rate"]
    assert doc["gse"]["spearman_heldout"] > 0.3  # the latent GSE ranks held-out demonstrations' progress
    assert np.isfinite(doc["dynamics"]["nstep_error"]) and np.isfinite(doc["dynamics"]["copy_last_error"])
    assert doc["n_train_demos"] == 5
    assert doc["random_walk"]["learned"]["n_seeds"] == 2 and seeds["roles"]["random_walk"] == [200_000, 200_001]
    for png in ("gse", "dynamics", "trace"):
        assert (tmp_path / f"learned-composition-{png}.png").stat().st_size > 0
    assert r["composed"]["n_seeds"] == 8
