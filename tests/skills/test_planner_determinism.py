"""Same query, same path, whatever the process planned before: RRT-Connect queries (one in the gear scene,
two around a synthetic obstacle) planned in two fresh processes in different orders, one query twice, give
identical paths and check counts. Before each query restarted OMPL's seed generator, a query's path
depended on how many OMPL RNGs the process had created (which cells a sweep worker had run)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
import hashlib, json, sys
import numpy as np
from skillweave.tasks.gear.env import GearAssemblyConfig, GearAssemblyEnv
from skillweave.tasks.gear.kinematics import GearKinematics
from skillweave.skills.motion_planning import JointSpacePlanner, PlannerConfig


class Pillar:
    def is_valid(self, q):
        return not (-0.1 < q[0] < 0.1 and abs(q[1]) < 0.5)


obs, _ = GearAssemblyEnv(GearAssemblyConfig(render=False)).reset(seed=0)
kin = GearKinematics(PlannerConfig(seed=0))
kin.sync(obs)
q0 = np.asarray(obs["observation.state"][:7], float)
peg = np.asarray(obs["peg_pose"][:3], float)
a = kin.ik(peg - [0.0, 0.08, 0.0], q0)  # beside the peg at its tip's height, to the other side of it
b = kin.ik(peg + [0.0, 0.08, 0.0], a)
pillar = JointSpacePlanner(Pillar(), -np.ones(7), np.ones(7), PlannerConfig(max_checks=50_000, seed=0))
queries = {
    "gear": (kin.planner, a, b),
    "pillar": (pillar, np.r_[-0.5, np.zeros(6)], np.r_[0.5, np.zeros(6)]),
    "pillar_2": (pillar, np.r_[-0.4, 0.1, np.zeros(5)], np.r_[0.6, -0.1, np.zeros(5)]),
}
out = []
for name in sys.argv[1].split(","):
    planner, start, goal = queries[name]
    path = planner.plan(start, goal)
    out.append([name, planner.last_planning_checks, hashlib.sha256(path.tobytes()).hexdigest()])
print(json.dumps(out))
"""


def _plan(order: str) -> list[list]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", SCRIPT, order], env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_rrt_connect_paths_do_not_depend_on_earlier_queries():
    first = _plan("gear,pillar,pillar_2")
    second = _plan("pillar_2,pillar,pillar,gear")
    seen: dict[str, tuple[int, str]] = {}
    for name, checks, digest in first + second:
        assert checks > 0, f"{name} was joined by a straight motion: it does not exercise RRT-Connect"
        assert seen.setdefault(name, (checks, digest)) == (checks, digest), name
    assert len(seen) == 3
