"""The sweep runner on a local Ray instance: the same results as in-process, and the instance it starts listens
on 127.0.0.1 only. Both tests read one instance, started once by the sweep itself: a Ray start costs seconds of
CPU, and two at once on one machine (two pytest-xdist workers) can time out."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from skillweave.experiments.random_walk import composed_cell
from skillweave.sweep import LOOPBACK, SweepBackend, run_cells

pytestmark = pytest.mark.ray


@pytest.fixture(scope="module")
def ray_sweep(sweep_cells):
    """Ray and the random-walk cells' results on it; the sweep starts the local instance itself."""
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        pytest.skip("a Ray instance is already running in this process")
    try:
        yield ray, run_cells(composed_cell, sweep_cells, SweepBackend(kind="ray", workers=2, progress=False))
    finally:
        ray.shutdown()


def test_ray_matches_local(ray_sweep, sweep_cells):
    _, on_ray = ray_sweep
    local = run_cells(composed_cell, sweep_cells, SweepBackend(workers=1, progress=False))
    assert np.array_equal(np.array(local), np.array(on_ray))


def test_local_ray_listens_on_loopback_only(ray_sweep):
    if shutil.which("ss") is None:
        pytest.skip("needs ss(8) to list listening sockets")
    ray, _ = ray_sweep
    assert ray.util.get_node_ip_address() == LOOPBACK
    table = subprocess.run(["ss", "-ltnp"], capture_output=True, text=True, check=True).stdout
    ours = [line.split()[3] for line in table.splitlines()[1:] if "gcs_server" in line or "raylet" in line]
    assert ours, "found no Ray listeners to check"
    assert all(addr.rsplit(":", 1)[0] in ("127.0.0.1", "[::ffff:127.0.0.1]") for addr in ours), ours
