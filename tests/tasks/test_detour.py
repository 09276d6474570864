"""The detour task: geometry, skills, demonstrator, metrics."""

from __future__ import annotations

import copy

import numpy as np

from skillweave.compose import Trace
from skillweave.compose.composer import run_activation
from skillweave.compose.trace import DecisionRecord, Outcome
from skillweave.tasks.detour import DEMO_SEQUENCE, GOAL, DetourEncoder, DetourEnv, demonstrate, make_library
from skillweave.tasks.detour.env import free
from skillweave.tasks.detour.metrics import wasted_activations


def _run(env, obs, name, rng=None):
    sk = {s.name: s for s in make_library()}[name]
    return run_activation(sk, env, obs, rng or np.random.default_rng(0), 40), sk.result()


def test_pocket_blocks_east_and_north_and_deepcopy_clones():
    env = DetourEnv()
    obs, _ = env.reset(options={"start": (1.0, 3.0)})
    (obs, *_), res = _run(env, obs, "E")
    assert res.status.value == "success" and 4.0 < obs[0] < 4.2 and obs[1] == 3.0  # stopped by the wall
    twin = copy.deepcopy(env)
    (a, *_), _ = _run(env, obs, "N")
    (b, *_), _ = _run(twin, obs.copy(), "N")
    np.testing.assert_array_equal(a, b)
    assert a[1] < 6.0  # the lip
    assert not free(np.array([4.3, 1.0])) and free(np.array([5.0, 3.0]))


def test_library_has_nine_skills_and_the_dock_needs_the_goal_near():
    lib = make_library()
    assert len(lib) == 9 and len({s.name for s in lib}) == 9
    dock = lib[0]
    assert dock.name == "dock" and dock.can_start(GOAL + np.array([0.0, 1.0]))
    assert not dock.can_start(np.array([1.0, 3.0]))
    east = {s.name: s for s in lib}["E"]
    assert not east.can_start(np.array([4.15, 3.0])) and east.can_start(np.array([1.0, 3.0]))


def test_demonstrations_reach_the_goal():
    eps = demonstrate([0, 1], make_library())
    for ep in eps:
        s = ep["observation.state"]
        assert np.linalg.norm(s[-1] - GOAL) < 0.1 and s[:, 1].max() > 6.2
        assert ep.metadata["skills"] == list(DEMO_SEQUENCE)
    assert DetourEncoder().encode(np.array([1.0, 2.0])).shape == (2,)


def test_wasted_activations_counts_no_rise():
    class G:
        def score(self, s):
            return np.asarray(s)[:, 0] / 10

    def rec(i, a, b):
        return DecisionRecord(i, a, {}, {}, {}, {}, "E", outcome=Outcome("success", 1, b))

    tr = Trace(["E"], [rec(0, [1, 3], [4, 3]), rec(1, [4, 3], [4, 3]), rec(2, [4, 3], [2, 3])])
    assert wasted_activations(tr, G()) == 2
    tr.success = True
    tr.decisions.append(rec(3, [2, 3], [2, 3]))
    assert wasted_activations(tr, G()) == 2  # the final, goal-reaching activation counts as progress
