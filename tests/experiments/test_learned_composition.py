import json
from dataclasses import replace

import numpy as np
import torch

from skillweave.experiments import learned_composition as lc
from skillweave.sweep import SweepBackend

torch.set_num_threads(1)


def test_tiny_run_writes_required_keys(tmp_path):
    base = lc.Config()
    cfg = replace(
        lc.make_config(quick=True, seeds=2),
        n_bc_demos=20,
        n_dmp_demos=4,
        rollouts_per_skill=4,
        vae_max_frames=200,
        seeds_per_cell=2,
        nstep=3,
        vae=replace(base.vae, epochs=2),
        policy=replace(base.policy, epochs=2),
        dynamics=replace(base.dynamics, epochs=5),
        gse=replace(base.gse, epochs=10),
        gse_image=replace(base.gse_image, epochs=3),
        random_walk=replace(base.random_walk, seeds=2, rollouts_per_skill=10, dynamics_epochs=3),
    )
    r = lc.run(cfg, tmp_path, SweepBackend(workers=1, progress=False))
    doc = json.loads((tmp_path / "learned-composition.json").read_text())
    for key in ("spearman_heldout", "coverage_90"):
        assert np.isfinite(doc["gse"][key])
    assert doc["dynamics"]["nstep_error"] >= 0 and doc["dynamics"]["copy_last_error"] >= 0
    assert 0 <= doc["composed"]["success_rate"] <= 1
    assert set(doc["single_skill"]) == set(lc.SKILL_NAMES)
    assert doc["n_train_demos"] == 5
    assert doc["random_walk"]["learned"]["n_seeds"] == 2
    for png in ("gse", "dynamics", "trace"):
        assert (tmp_path / f"learned-composition-{png}.png").stat().st_size > 0
    assert r["composed"]["n_seeds"] == 2
