"""Skills from salience (skills/discovery.py) on hand-made nodes and demonstrations."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from skillweave.core.validation import InvalidInputError
from skillweave.interact.nodes import NodeConfig, NodeSet
from skillweave.skills.discovery import (
    DiscoveryConfig,
    SegmentSkill,
    discover_skills,
    segment_bounds,
    subgoals_from_salience,
)

WAYPOINTS = np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 0.0]])


def _demos(n: int = 4, seed: int = 0) -> list[np.ndarray]:
    """Straight legs start → (2, 1) → (4, 0), 0.1 per step, a little noise."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        legs = [np.linspace(a, b, int(np.linalg.norm(b - a) / 0.1) + 1)[:-1] for a, b in pairwise(WAYPOINTS)]
        p = np.concatenate([*legs, WAYPOINTS[-1:]]) + rng.normal(0, 0.01, (sum(len(x) for x in legs) + 1, 2))
        out.append(p)
    return out


def test_touching_salient_nodes_merge_into_ordered_subgoals():
    demos = _demos()
    nodes = NodeSet.from_demonstrations(demos, NodeConfig(stride=1))  # a node every 0.1
    # salient: the nodes within 0.25 of the middle waypoint (several, 0.1 apart) and of the end
    d_mid = np.linalg.norm(nodes.centers - WAYPOINTS[1], axis=1)
    d_end = np.linalg.norm(nodes.centers - WAYPOINTS[2], axis=1)
    salient = (d_mid < 0.25) | (d_end < 0.25)
    assert salient.sum() >= 6
    goals = subgoals_from_salience(nodes, salient, demos, merge_gap=0.12)
    assert len(goals) == 2  # one per region, in the order the demonstrations visit them
    assert np.linalg.norm(goals[0].center - WAYPOINTS[1]) < 0.15
    assert np.linalg.norm(goals[1].center - WAYPOINTS[2]) < 0.15
    assert goals[0].order < goals[1].order
    bounds = segment_bounds(demos, goals)
    assert [len(b) for b in bounds] == [4, 4]
    for (i0, a0, b0), (i1, a1, b1) in zip(bounds[0], bounds[1]):
        assert i0 == i1 and a0 == 0 and b0 == a1 and b1 > a1  # consecutive cuts
    with pytest.raises(InvalidInputError):
        subgoals_from_salience(nodes, salient[:-1], demos)


def test_discovered_skills_chain_from_the_start_to_the_goal():
    demos = _demos()
    nodes = NodeSet.from_demonstrations(demos)
    salient = np.linalg.norm(nodes.centers - WAYPOINTS[1], axis=1) < 0.15  # the end is not marked salient
    lib = discover_skills(demos, nodes, salient, lambda o: np.asarray(o)[:2], max_step=0.5,
                          config=DiscoveryConfig(init_margin=0.1))
    # the middle sub-goal plus the demonstrations' end ball (the task goal) → two skills
    assert lib.n_skills == 2 and all(isinstance(s, SegmentSkill) for s in lib.skills)
    first, second = lib.skills
    start = np.array([0.05, -0.05])
    assert first.can_start(start) and not second.can_start(start)
    rng = np.random.default_rng(0)
    pos = start
    for s in lib.skills:
        assert s.can_start(pos)
        s.on_selected(pos, rng)
        for _ in range(200):
            a = s.step(pos)
            assert np.linalg.norm(a) <= 0.5 + 1e-9
            pos = pos + a
            if s.pterm(pos) >= 1.0:
                break
        assert np.linalg.norm(pos - s.end.center) < 0.05  # the plan ends at the sub-goal's centre
    assert np.linalg.norm(pos - WAYPOINTS[2]) < 0.1
