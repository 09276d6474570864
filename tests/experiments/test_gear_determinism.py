"""Same seeds, same data, idle or under load: a gear demonstration and an OMPL-planned pick recorded in two
processes, one with every core busy, are equal array for array (no wall-clock budget shapes any data)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
import sys, numpy as np
from skillweave.tasks.gear.training import TrainingConfig, _demo_cell, world
from skillweave.compose.composer import run_activation
from skillweave.tasks.gear.library import mp_skill
cfg = TrainingConfig(image_size=32, demo_hold_steps=2)
d = _demo_cell(1003, cfg)
env, kin, scfg = world(cfg)
obs, _ = env.reset(seed=7)
sk = mp_skill("MP_pick", "pick", kin, scfg)
obs, *_ = run_activation(sk, env, obs, np.random.default_rng(7), 300)
np.savez(sys.argv[1], **{k.replace(".", "_"): v for k, v in d.features.items()},
         plan=sk.plan, state=obs["observation.state"], status=np.array(sk.result().status.value))
"""


def _record(out: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-c", SCRIPT, str(out)], env=env, capture_output=True, text=True,
                          timeout=300)


def test_demonstration_and_planned_pick_identical_under_cpu_load(tmp_path):
    idle = _record(tmp_path / "idle.npz")
    assert idle.returncode == 0, idle.stderr[-2000:]
    spin = "import time\nt = time.time()\nwhile time.time() - t < 60: pass"
    hogs = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(os.cpu_count() or 1)]
    try:
        loaded = _record(tmp_path / "loaded.npz")
    finally:
        for h in hogs:
            h.kill()
    assert loaded.returncode == 0, loaded.stderr[-2000:]
    a, b = np.load(tmp_path / "idle.npz"), np.load(tmp_path / "loaded.npz")
    assert sorted(a.files) == sorted(b.files) and len(a["plan"]) > 10
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k
