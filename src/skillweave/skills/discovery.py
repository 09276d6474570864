"""Skills from salience (issue 21 part 3: ch. 5 feeds ch. 3).

LfII (``interact/lfii.py``) leaves ball nodes over the demonstrations, and salience (``interact/salience.py``)
marks the nodes the task needs. Here the salient nodes become sub-goals and the demonstrations are cut at
them; every segment between consecutive sub-goals becomes a skill c_ω:

- **sub-goals** (:func:`subgoals_from_salience`): salient nodes whose balls touch (within ``merge_gap``) are
  one sub-goal — a target region is usually covered by a few overlapping nodes — and its ball is the minimum
  enclosing ball of the member nodes' points (one observation per demonstration each). Sub-goals are ordered
  by when the demonstrations first enter them (median over demonstrations); ones fewer than
  ``min_visit_share`` of the demonstrations enter are dropped.
- **segments** (:func:`segment_demonstrations`): each demonstration is cut where it is closest to a
  sub-goal's centre during its first visit after the previous cut; segment 0 runs from the demonstration's
  start to the first sub-goal. The demonstrations' ends are the task's goal, so the ball of the end states is
  a sub-goal too: it closes a tail segment when the last salient sub-goal is not already there.
- **skills** (:func:`discover_skills`): a DMP (``skills/dmp.py``) fitted on the segment's node-space paths
  plays from the current state to the end sub-goal's centre (π_ω); I_ω is "inside the ball it starts in"
  (the start sub-goal, or for segment 0 the ball of the demonstrations' starts), inflated by
  ``init_margin``; β_ω fires once the plan, which ends at the end sub-goal's centre, is played. The outcome
  model D_ω is learned afterwards from the skill's own rollouts (``collect_activations`` →
  ``RetrievalModel``), as for any other skill.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.interact.miniball import minimum_enclosing_ball
from skillweave.interact.nodes import NodeSet
from skillweave.skills.dmp import DMPConfig, DMPModel, DMPSkill


@dataclass(frozen=True)
class DiscoveryConfig:
    """Args:
    merge_gap: salient balls whose surfaces are closer than this are one sub-goal.
    min_visit_share: a sub-goal must be entered by at least this share of the demonstrations.
    init_margin: I_ω is the start ball with its radius grown by this (node-space units).
    dt: DMP time step; the DMP plays as many waypoints as the segments' median length.
    n_weights_per_dim: DMP forcing-term basis functions per dimension.
    min_segment: segments shorter than this many steps are left out of the DMP fit.
    min_clean: pieces without an intervened step needed to fit on those alone (see :func:`discover_skills`).
    """

    merge_gap: float = 0.05
    min_visit_share: float = 0.5
    init_margin: float = 0.3
    dt: float = 0.02
    n_weights_per_dim: int = 10
    min_segment: int = 3
    min_clean: int = 2


@dataclass
class SubGoal:
    """A salient region: ``center`` (d,), ``radius``, the salient ``nodes`` it merges, ``order`` (median
    first-entry time over the demonstrations, as a share of each demonstration's length)."""

    center: np.ndarray
    radius: float
    nodes: list[int]
    order: float = 0.0

    def contains(self, states: np.ndarray, margin: float = 0.0) -> np.ndarray:
        return np.linalg.norm(np.atleast_2d(states) - self.center, axis=1) <= self.radius + margin + 1e-9


def _first_entry(path: np.ndarray, goal: SubGoal, start: int = 0) -> int | None:
    inside = np.flatnonzero(goal.contains(path[start:]))
    return None if inside.size == 0 else int(start + inside[0])


def subgoals_from_salience(nodes: NodeSet, salient: np.ndarray, demos: Sequence[np.ndarray],
                           merge_gap: float = 0.05, min_visit_share: float = 0.5) -> list[SubGoal]:
    """Merge touching salient nodes into sub-goals, ordered by when the demonstrations (node-space paths,
    each (T_i, d)) first enter them."""
    salient = np.asarray(salient, bool)
    if salient.shape != (len(nodes),):
        raise InvalidInputError(f"salient must have shape ({len(nodes)},), got {salient.shape}")
    idx = np.flatnonzero(salient)
    c, r = nodes.centers[idx], nodes.radii[idx]
    parent = list(range(len(idx)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(idx)):
        for j in range(i + 1, len(idx)):
            if np.linalg.norm(c[i] - c[j]) <= r[i] + r[j] + merge_gap:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(len(idx)):
        groups.setdefault(find(i), []).append(int(idx[i]))
    out = []
    for members in groups.values():
        pts = np.concatenate([nodes.nodes[m].points for m in members])
        ball = minimum_enclosing_ball(pts)
        g = SubGoal(np.asarray(ball.center, np.float64), float(ball.radius), sorted(members))
        times = [t / max(len(p) - 1, 1) for p in demos if (t := _first_entry(p, g)) is not None]
        if len(times) >= min_visit_share * len(demos):
            g.order = float(np.median(times))
            out.append(g)
    return sorted(out, key=lambda g: g.order)


def segment_bounds(demos: Sequence[np.ndarray], subgoals: Sequence[SubGoal]) -> list[list[tuple[int, int, int]]]:
    """Cut every demonstration (T_i, d) at the sub-goals, in order: segment k ends where the first visit to
    sub-goal k (after the previous cut) comes closest to its centre. Returns, per segment, ``(demo, start,
    end)`` index triples (states ``start..end`` inclusive); a demonstration that misses sub-goal k contributes
    to neither segment k nor the later ones."""
    segs: list[list[tuple[int, int, int]]] = [[] for _ in subgoals]
    for i, path in enumerate(demos):
        cut = 0
        for k, g in enumerate(subgoals):
            t_in = _first_entry(path, g, cut)
            if t_in is None:
                break
            inside = g.contains(path[t_in:])
            run = int(np.argmin(inside)) if not inside.all() else len(inside)  # first step outside again
            window = path[t_in : t_in + max(run, 1)]
            t_end = t_in + int(np.argmin(np.linalg.norm(window - g.center, axis=1)))
            segs[k].append((i, cut, t_end))
            cut = t_end
    return segs


def segment_demonstrations(demos: Sequence[np.ndarray], subgoals: Sequence[SubGoal]) -> list[list[np.ndarray]]:
    """The pieces of :func:`segment_bounds`: per segment, the demonstrations' paths between the cuts."""
    return [[demos[i][a : b + 1] for i, a, b in seg] for seg in segment_bounds(demos, subgoals)]


class SegmentSkill(DMPSkill):
    """A discovered skill: a DMP from the current state to the end sub-goal's centre, applicable inside its
    start ball (``start_center``, ``start_radius``), terminating when the plan (ending at the centre) is played.

    Args:
        name: skill name.
        model: the DMP fitted on the segment's paths.
        start_center / start_radius: I_ω's ball in node space (margin included).
        end: the sub-goal the segment ends in (the DMP's goal is its centre).
        node_state: shared state → node-space vector (the DMP's S_ω).
        max_step: each action (a displacement) is capped at this norm.
    """

    def __init__(self, name: str, model: DMPModel, start_center: np.ndarray, start_radius: float, end: SubGoal,
                 node_state: Callable[[Any], np.ndarray], max_step: float) -> None:
        self.start_center, self.start_radius, self.end = np.asarray(start_center, np.float64), float(start_radius), end
        self._node_state = node_state
        self.max_step = float(max_step)
        super().__init__(name, model, goal=end.center, state_key=None, action="delta",
                         to_env=self._cap, can_start=self._inside_start)
        self.dims = None

    def observe(self, shared_state: Any) -> np.ndarray:
        return np.asarray(self._node_state(shared_state), np.float64).reshape(-1)

    def _inside_start(self, shared_state: Any) -> bool:
        return bool(np.linalg.norm(self.observe(shared_state) - self.start_center) <= self.start_radius)

    def _cap(self, action: np.ndarray, shared_state: Any) -> np.ndarray:
        n = float(np.linalg.norm(action))
        return action if n <= self.max_step else action * (self.max_step / n)


@dataclass
class DiscoveredLibrary:
    """What :func:`discover_skills` found: the sub-goals, the demonstration segments and one skill each."""

    subgoals: list[SubGoal]
    segments: list[list[np.ndarray]]
    skills: list[SegmentSkill] = field(default_factory=list)
    start_ball: tuple[np.ndarray, float] = (np.zeros(0), 0.0)

    @property
    def n_skills(self) -> int:
        return len(self.skills)


def discover_skills(demos: Sequence[np.ndarray], nodes: NodeSet, salient: np.ndarray,
                    node_state: Callable[[Any], np.ndarray], max_step: float,
                    config: DiscoveryConfig | None = None,
                    intervened: Sequence[np.ndarray] | None = None) -> DiscoveredLibrary:
    """Sub-goals from the salient nodes, the demonstrations (node-space paths (T_i, d) of *successful*
    demonstrations: their ends are the task goal) cut at them, and a :class:`SegmentSkill` per segment with
    enough pieces (``node_state`` maps a shared state to node space).

    ``intervened`` (per demonstration, (T_i,) flags of the steps LfII pushed, D_I): as LfII trains π on
    D \\ D_I, a segment's DMP is fitted on its pieces without a pushed step when it has at least
    ``min_clean`` of them (else on all its pieces)."""
    cfg = config or DiscoveryConfig()
    if not demos:
        raise InvalidInputError("discover_skills needs at least one demonstration")
    goals = subgoals_from_salience(nodes, salient, demos, cfg.merge_gap, cfg.min_visit_share)
    ends = minimum_enclosing_ball(np.stack([p[-1] for p in demos]))
    end_goal = SubGoal(np.asarray(ends.center, np.float64), float(ends.radius), [], 1.0)
    if not goals or np.linalg.norm(goals[-1].center - end_goal.center) > goals[-1].radius + end_goal.radius:
        goals.append(end_goal)  # the demonstrations' end (the task goal) is past the last salient sub-goal
    bounds = segment_bounds(demos, goals)
    segs = [[demos[i][a : b + 1] for i, a, b in seg] for seg in bounds]
    starts = np.stack([p[0] for p in demos])
    b = minimum_enclosing_ball(starts)
    lib = DiscoveredLibrary(goals, segs, start_ball=(np.asarray(b.center, np.float64), float(b.radius)))
    for k, (g, seg) in enumerate(zip(goals, bounds)):
        pieces = [demos[i][a : b + 1] for i, a, b in seg if b - a >= cfg.min_segment]
        if intervened is not None:
            clean = [demos[i][a : b + 1] for i, a, b in seg
                     if b - a >= cfg.min_segment and not np.any(intervened[i][a:b])]
            pieces = clean if len(clean) >= cfg.min_clean else pieces
        if not pieces:
            continue
        steps = int(np.median([len(p) - 1 for p in pieces]))
        model = DMPModel(pieces[0].shape[1], DMPConfig(execution_time=steps * cfg.dt, dt=cfg.dt,
                                                        n_weights_per_dim=cfg.n_weights_per_dim)).fit(pieces)
        c0, r0 = lib.start_ball if k == 0 else (goals[k - 1].center, goals[k - 1].radius)
        lib.skills.append(SegmentSkill(f"segment{k}", model, c0, r0 + cfg.init_margin, g, node_state, max_step))
    return lib


__all__ = ["DiscoveredLibrary", "DiscoveryConfig", "SegmentSkill", "SubGoal", "discover_skills",
           "segment_bounds", "segment_demonstrations", "subgoals_from_salience"]
