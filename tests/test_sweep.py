"""Sweep runner: same seeds give identical results in-process and on a process pool (on Ray:
tests/test_sweep_ray_bind.py)."""

from __future__ import annotations

import pytest

from skillweave.experiments.random_walk import composed_cell
from skillweave.sweep import SweepBackend, run_cells


def test_local_pool_matches_in_process(sweep_cells):
    serial = run_cells(composed_cell, sweep_cells, SweepBackend(workers=1, progress=False))
    pooled = run_cells(composed_cell, sweep_cells, SweepBackend(workers=2, progress=False))
    assert serial == pooled
    assert all(len(r) == 3 for r in serial)


def test_unknown_backend_is_rejected():
    with pytest.raises(ValueError, match="unknown sweep backend"):
        SweepBackend(kind="slurm")
