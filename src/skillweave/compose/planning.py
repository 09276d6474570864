"""Selection over sequences of skills: beam search and a sampling tree search (MCTS) on the skill-outcome
models, with the goal scorer as the value of every node (issue 21, part 1).

Eq. 10 scores one skill ahead; these planners chain predicted activation ends. A node is a set of P
particles — planning states where a sequence of skills is predicted to leave the world — and its score is
the mean goal score of its particles. A plan's value is the best discounted score along it,

    V(ω_1 … ω_k) = max_{i ≤ k} γ^{i-1} mean_P G(end of ω_1 … ω_i),

the same "stop where it is best" value as the composer's exhaustive lookahead (``ComposerConfig.lookahead``),
and the score of a first skill is the value of the best plan found that begins with it. With depth 1 both
planners return Eq. 10's scores unchanged. Children of a node are predicted by drawing one end per particle
from each skill's outcome model, so particles carry the outcome distribution down the tree (a sampling tree
search); every expansion predicts all skills of all nodes being expanded in one batched call
(:func:`~skillweave.compose.composer.sample_ends`, which groups models of one batch key) and scores all
children in one goal-scorer call.

* :class:`BeamPlanner`: level by level, every skill from each of the ``width`` kept nodes; the next beam keeps
  the best ``per_branch`` nodes of every first skill (so a branch whose first step regresses — the detour —
  survives to show what it leads to) and fills the rest by score.
* :class:`MCTSPlanner`: ``iterations`` rounds, each selecting ``leaves`` leaves by UCB on the nodes' values
  (max backups, the GSE score as the leaf value), expanding them together.

Use: ``Composer(skills, scorer, encoder, config, initiation=..., planner=BeamPlanner(depth=3))``. A decision's
:class:`PlanResult` (best plan, node count) is ``Decision.plan``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from skillweave.compose.composer import sample_ends
from skillweave.core.skill import Skill


@dataclass
class PlanResult:
    """One decision's search.

    Args:
        scores: first skill → value of the best plan found that starts with it.
        plan: the best plan's skill names (its first is what the composer runs).
        value: that plan's value.
        nodes: predicted nodes (skill outcomes) in the search, the first level included.
        depth: the deepest level reached.
        calls: batched expansion calls (each: one model call per batch key and one scorer call).
    """

    scores: dict[str, float]
    plan: list[str]
    value: float
    nodes: int
    depth: int
    calls: int = 0


class _Expander:
    """Batched children of a set of nodes: every usable skill from every node's particles."""

    def __init__(self, composer: Any, usable: list[Skill], rng: np.random.Generator, allow_repeat: bool) -> None:
        self.c, self.usable, self.rng, self.allow_repeat = composer, usable, rng, allow_repeat
        self.names = [s.name for s in usable]
        self.calls = 0

    def expand(self, parts: np.ndarray, last: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """parts (B, P, d) particles of B nodes, ``last`` (B,) the name index that reached each →
        (parent (C,), skill index (C,), particles (C, P, d), mean score (C,)) of the C applicable children."""
        b, p, d = parts.shape
        ok = np.ones((b, len(self.usable)), bool)
        if self.c.initiation is not None:
            ok = np.asarray(self.c.initiation.applicable(parts.mean(1), self.names), bool)
        if not self.allow_repeat:
            ok &= np.arange(len(self.usable))[None, :] != last[:, None]
        ends = sample_ends(self.usable, parts.reshape(b * p, d), 1, self.rng, self.c.config.horizon)
        self.calls += 1
        par, sk, kids = [], [], []
        for j, n in enumerate(self.names):
            if n not in ends:
                continue
            rows = np.flatnonzero(ok[:, j])
            if len(rows):
                par.append(rows)
                sk.append(np.full(len(rows), j))
                kids.append(ends[n][:, 0].reshape(b, p, d)[rows])
        if not par:
            return np.zeros(0, int), np.zeros(0, int), np.zeros((0, p, d)), np.zeros(0)
        kid = np.concatenate(kids)
        g = np.asarray(self.c.scorer.score(kid.reshape(-1, d)), np.float64).reshape(len(kid), p)
        g = np.where(np.isfinite(g), g, -np.inf).mean(1)
        return np.concatenate(par), np.concatenate(sk), kid, g


def _roots(usable: list[Skill], roots: dict[str, np.ndarray], scores: dict[str, float], particles: int
           ) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    names = [n for n in roots if scores.get(n) is not None]
    index = {s.name: i for i, s in enumerate(usable)}
    parts = np.stack([roots[n][:particles] for n in names]) if names else np.zeros((0, particles, 0))
    g = np.array([scores[n] for n in names], np.float64)
    last = np.array([index.get(n, -1) for n in names], int)
    return names, parts, g, last


@dataclass
class BeamPlanner:
    """Beam search over skill sequences (see the module docstring).

    Args:
        depth: skills per plan (1: Eq. 10).
        width: nodes kept per level.
        per_branch: of those, the best this many of every first skill are kept first.
        particles: P states per node (the first level takes the first P of Eq. 10's samples).
        discount: γ per activation.
        allow_repeat: whether a skill may follow itself (a move repeated is a longer move).
    """

    depth: int = 3
    width: int = 9
    per_branch: int = 1
    particles: int = 4
    discount: float = 0.95
    allow_repeat: bool = True
    name: str = field(default="beam", init=False)

    def __post_init__(self) -> None:
        if self.depth < 1 or self.width < 1 or self.particles < 1 or self.per_branch < 0:
            raise ValueError(f"BeamPlanner needs depth, width, particles >= 1 and per_branch >= 0, got {self}")

    def plan(self, composer: Any, state: np.ndarray, roots: dict[str, np.ndarray], usable: list[Skill],
             rng: np.random.Generator, scores: dict[str, float]) -> PlanResult:
        names, parts, g, last = _roots(usable, roots, scores, self.particles)
        if not names:
            return PlanResult({}, [], -math.inf, 0, 0)
        ex = _Expander(composer, usable, rng, self.allow_repeat)
        best = g.copy()  # per first skill
        best_plan = [[n] for n in names]
        first = np.arange(len(names))
        seqs = [[n] for n in names]
        nodes, level = len(names), 1
        for level in range(2, self.depth + 1):
            par, sk, kid, kg = ex.expand(parts, last)
            if not len(par):
                level -= 1
                break
            nodes += len(par)
            f = first[par]
            v = self.discount ** (level - 1) * kg
            for i in np.argsort(v, kind="stable"):  # ascending: the best child of a branch is written last
                if v[i] > best[f[i]]:
                    best[f[i]] = v[i]
                    best_plan[f[i]] = [*seqs[par[i]], ex.names[sk[i]]]
            keep = self._select(f, kg)
            parts, last, first = kid[keep], sk[keep], f[keep]
            seqs = [[*seqs[par[i]], ex.names[sk[i]]] for i in keep]
        top = int(np.argmax(best))
        return PlanResult({n: float(v) for n, v in zip(names, best)}, best_plan[top], float(best[top]), nodes,
                          level, ex.calls)

    def _select(self, first: np.ndarray, g: np.ndarray) -> np.ndarray:
        order = np.argsort(-g, kind="stable")
        keep: list[int] = []
        if self.per_branch:
            taken: dict[int, int] = {}
            for i in order:
                if taken.get(first[i], 0) < self.per_branch:
                    taken[first[i]] = taken.get(first[i], 0) + 1
                    keep.append(int(i))
        chosen = set(keep)
        keep = sorted(keep, key=lambda i: -g[i])[: self.width]
        chosen = set(keep)
        keep += [int(i) for i in order if i not in chosen][: self.width - len(keep)]
        return np.array(keep, int)


class _Node:
    __slots__ = ("children", "closed", "depth", "first", "g", "last", "parts", "seq", "value", "visits")

    def __init__(self, parts: np.ndarray, g: float, last: int, depth: int, first: int, seq: list[str],
                 value: float, closed: bool) -> None:
        self.parts, self.g, self.last, self.depth, self.first, self.seq = parts, g, last, depth, first, seq
        self.value, self.closed = value, closed
        self.children: list[_Node] = []
        self.visits = 0


@dataclass
class MCTSPlanner:
    """Sampling tree search with UCB selection, the goal score as leaf value and max backups.

    Args:
        depth: skills per plan (1: Eq. 10).
        iterations: selection / expansion rounds per decision.
        leaves: leaves selected per round (virtual visits keep them apart) and expanded in one batched call.
        particles: P states per node.
        exploration: c of UCB, value + c·sqrt(ln N_parent / (1 + N_child)).
        discount: γ per activation.
        allow_repeat: whether a skill may follow itself.
    """

    depth: int = 3
    iterations: int = 3
    leaves: int = 8
    particles: int = 4
    exploration: float = 0.3
    discount: float = 0.95
    allow_repeat: bool = True
    name: str = field(default="mcts", init=False)

    def __post_init__(self) -> None:
        if self.depth < 1 or self.iterations < 0 or self.leaves < 1 or self.particles < 1:
            raise ValueError(f"MCTSPlanner needs depth, leaves, particles >= 1, iterations >= 0, got {self}")

    def plan(self, composer: Any, state: np.ndarray, roots: dict[str, np.ndarray], usable: list[Skill],
             rng: np.random.Generator, scores: dict[str, float]) -> PlanResult:
        names, parts, g, last = _roots(usable, roots, scores, self.particles)
        if not names:
            return PlanResult({}, [], -math.inf, 0, 0)
        ex = _Expander(composer, usable, rng, self.allow_repeat)
        root = _Node(np.zeros((0,)), -math.inf, -1, 0, -1, [], -math.inf, False)
        root.children = [_Node(parts[i], g[i], last[i], 1, i, [n], g[i], self.depth <= 1)
                         for i, n in enumerate(names)]
        nodes, deepest = len(names), 1
        for _ in range(self.iterations):
            paths: list[list[_Node]] = []
            for _ in range(self.leaves):
                path = self._select(root)
                if path is None:
                    break
                if all(path[-1] is not p[-1] for p in paths):
                    paths.append(path)
            if not paths:
                break
            leaves = [p[-1] for p in paths]
            par, sk, kid, kg = ex.expand(np.stack([n.parts for n in leaves]), np.array([n.last for n in leaves]))
            for i in range(len(par)):
                leaf = leaves[par[i]]
                d = leaf.depth + 1
                v = self.discount ** (d - 1) * kg[i]
                leaf.children.append(_Node(kid[i], kg[i], int(sk[i]), d, leaf.first, [*leaf.seq, ex.names[sk[i]]],
                                           v, d >= self.depth))
                deepest = max(deepest, d)
            nodes += len(par)
            for path in paths:
                self._backup(path)
        values = [c.value for c in root.children]
        top = root.children[int(np.argmax(values))]
        plan = top
        while plan.children and max(c.value for c in plan.children) >= plan.value:
            plan = max(plan.children, key=lambda c: c.value)
        return PlanResult({n: float(c.value) for n, c in zip(names, root.children)}, plan.seq, float(top.value),
                          nodes, deepest, ex.calls)

    def _select(self, root: _Node) -> list[_Node] | None:
        while True:
            path, node = [root], root
            while node.children or node is root:
                open_ = [c for c in node.children if not c.closed]
                if not open_:
                    node.closed = True  # exhausted: retry from the root without it
                    break
                logn = math.log(node.visits + 1.0)
                node = max(open_, key=lambda c: c.value + self.exploration * math.sqrt(logn / (1.0 + c.visits)))
                path.append(node)
            else:
                for n in path:
                    n.visits += 1  # counted at selection: a virtual visit keeps the round's other leaves apart
                node.closed = True  # expanded this round; its children carry the search on
                return path
            if root.closed:
                return None

    def _backup(self, path: list[_Node]) -> None:
        for n in reversed(path[1:]):
            if n.children:
                n.value = max(self.discount ** (n.depth - 1) * n.g, max(c.value for c in n.children))
                n.closed = all(c.closed for c in n.children)
        root = path[0]
        root.closed = all(c.closed for c in root.children)
