"""Sweep runner: same seeds give identical results in-process, on a process pool and on Ray."""

from __future__ import annotations

import numpy as np
import pytest

from skillweave.experiments.random_walk import composed_cell, make_config
from skillweave.sweep import SweepBackend, run_cells


def _cells():
    cfg = make_config(quick=True)
    grid = [(p, q) for p in (0.0, 0.3) for q in (0.0, 0.3)]
    return [dict(n_states=30, dyn_noise=p, goal_noise=q, seeds=[1, 2, 3], cfg=cfg) for p, q in grid]


def test_local_pool_matches_in_process():
    serial = run_cells(composed_cell, _cells(), SweepBackend(workers=1, progress=False))
    pooled = run_cells(composed_cell, _cells(), SweepBackend(workers=2, progress=False))
    assert serial == pooled
    assert all(len(r) == 3 for r in serial)


@pytest.mark.ray
def test_ray_matches_local():
    ray = pytest.importorskip("ray")
    local = run_cells(composed_cell, _cells(), SweepBackend(workers=1, progress=False))
    try:
        on_ray = run_cells(composed_cell, _cells(), SweepBackend(kind="ray", workers=2, progress=False))
    finally:
        ray.shutdown()
    assert np.array_equal(np.array(local), np.array(on_ray))


def test_unknown_backend_is_rejected():
    with pytest.raises(ValueError, match="unknown sweep backend"):
        SweepBackend(kind="slurm")
