"""The local Ray instance started by the sweep runner listens on 127.0.0.1 only."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from skillweave.sweep import LOOPBACK, _loopback_ray_init


@pytest.mark.ray
def test_local_ray_listens_on_loopback_only():
    ray = pytest.importorskip("ray")
    if shutil.which("ss") is None:
        pytest.skip("needs ss(8) to list listening sockets")
    if ray.is_initialized():
        pytest.skip("a Ray instance is already running in this process")
    _loopback_ray_init(ray, num_cpus=1, log_to_driver=False)
    try:
        assert ray.util.get_node_ip_address() == LOOPBACK
        table = subprocess.run(["ss", "-ltnp"], capture_output=True, text=True, check=True).stdout
        ours = [line.split()[3] for line in table.splitlines()[1:] if "gcs_server" in line or "raylet" in line]
    finally:
        ray.shutdown()
    assert ours, "found no Ray listeners to check"
    assert all(addr.rsplit(":", 1)[0] in ("127.0.0.1", "[::ffff:127.0.0.1]") for addr in ours), ours
