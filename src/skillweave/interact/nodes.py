"""Ball nodes and the task graph G = (V, E) of §5.3.1 (Fig 33).

A node is a hypersphere holding at least one observation from every demonstration. Nodes are seeded on
the first demonstration (every ``stride``-th observation) and take, from each other demonstration, its
observation nearest to the node; after every new demonstration each node adds that demonstration's
nearest observation and its minimum enclosing ball is recomputed. Where demonstrations agree (e.g. at a
target every demonstration must pass within 0.2) nodes stay tight; where they spread, nodes grow.

The graph starts fully connected; :meth:`NodeGraph.prune` keeps only the edges some demonstration
traverses directly (its sequence of nodes, consecutive distinct entries), surfacing the chain structure.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from skillweave.core.validation import InvalidInputError, check_finite
from skillweave.interact.miniball import minimum_enclosing_ball


@dataclass(frozen=True)
class NodeConfig:
    """Args:
    stride: seed a node at every stride-th observation of the first demonstration.
    method: minimum enclosing ball method (``"auto"``: exact Welzl in low d, Frank–Wolfe above).
    """

    stride: int = 3
    method: str = "auto"


@dataclass
class BallNode:
    """Args:
    points: member observations, shape (n_demos, d) — one per demonstration.
    center: shape (d,).
    radius: ball radius.
    """

    points: np.ndarray
    center: np.ndarray
    radius: float


@dataclass
class NodeSet:
    """The nodes V; :meth:`update` adds a demonstration."""

    config: NodeConfig = field(default_factory=NodeConfig)
    nodes: list[BallNode] = field(default_factory=list)
    n_demos: int = 0

    @classmethod
    def from_demonstrations(cls, demos: Sequence[np.ndarray], config: NodeConfig | None = None) -> NodeSet:
        """Initialise from demonstrations, each an array of node-space observations (T_i, d)."""
        config = config or NodeConfig()
        if len(demos) < 1:
            raise InvalidInputError("nodes need at least one demonstration")
        first = check_finite(demos[0], "demonstration 0")
        if first.ndim != 2 or first.shape[0] == 0:
            raise InvalidInputError(f"a demonstration must have shape (T >= 1, d), got {first.shape}")
        ns = cls(config=config)
        seeds = first[:: config.stride]
        ns.nodes = [BallNode(points=s[None].copy(), center=s.copy(), radius=0.0) for s in seeds]
        ns.n_demos = 1
        for d in demos[1:]:
            ns.update(d)
        return ns

    @property
    def centers(self) -> np.ndarray:
        """shape (n_nodes, d)."""
        return np.stack([n.center for n in self.nodes])

    @property
    def radii(self) -> np.ndarray:
        """shape (n_nodes,)."""
        return np.array([n.radius for n in self.nodes])

    def __len__(self) -> int:
        return len(self.nodes)

    def update(self, demo: np.ndarray) -> None:
        """Add one demonstration (T, d): each node takes its nearest observation and is re-balled."""
        obs = check_finite(demo, "demonstration")
        if obs.ndim != 2 or obs.shape[0] == 0 or (self.nodes and obs.shape[1] != self.nodes[0].center.shape[0]):
            raise InvalidInputError(f"demonstration must have shape (T >= 1, d) matching the nodes, got {obs.shape}")
        c = self.centers
        d2 = (c * c).sum(1)[:, None] + (obs * obs).sum(1)[None] - 2 * c @ obs.T
        nearest = np.argmin(d2, axis=1)
        for node, j in zip(self.nodes, nearest):
            node.points = np.vstack([node.points, obs[j]])
            ball = minimum_enclosing_ball(node.points, method=self.config.method)
            node.center, node.radius = ball.center, ball.radius
        self.n_demos += 1

    def assign(self, obs: np.ndarray) -> np.ndarray:
        """For observations (T, d): index of the containing node with the nearest centre, −1 if none."""
        c, r = self.centers, self.radii
        dist = np.linalg.norm(obs[:, None, :] - c[None], axis=-1)
        inside = dist <= r[None] + 1e-9
        dist = np.where(inside, dist, np.inf)
        idx = np.argmin(dist, axis=1)
        return np.where(inside.any(axis=1), idx, -1)


class NodeGraph:
    """Undirected graph over node indices; starts fully connected (G_1 of Fig 33)."""

    def __init__(self, n_nodes: int):
        self.adjacency = ~np.eye(n_nodes, dtype=bool)

    @property
    def n_edges(self) -> int:
        return int(self.adjacency.sum() // 2)

    def prune(self, sequences: Sequence[np.ndarray]) -> None:
        """Keep only edges between consecutive distinct nodes of some node sequence (−1 entries skipped)."""
        keep = np.zeros_like(self.adjacency)
        for seq in sequences:
            s = np.asarray(seq)
            s = s[s >= 0]
            if s.size < 2:
                continue
            change = np.flatnonzero(s[1:] != s[:-1])
            a, b = s[change], s[change + 1]
            keep[a, b] = True
            keep[b, a] = True
        self.adjacency &= keep

    def degree(self) -> np.ndarray:
        return self.adjacency.sum(axis=1)


def disc_iou(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> float:
    """Intersection over union of two discs in 2-D (exact)."""
    d = float(np.linalg.norm(np.asarray(c1) - np.asarray(c2)))
    a1, a2 = np.pi * r1**2, np.pi * r2**2
    if d >= r1 + r2:
        inter = 0.0
    elif d <= abs(r1 - r2):
        inter = min(a1, a2)
    else:
        x1 = np.clip((d**2 + r1**2 - r2**2) / (2 * d * r1), -1, 1)
        x2 = np.clip((d**2 + r2**2 - r1**2) / (2 * d * r2), -1, 1)
        k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)
        inter = r1**2 * np.arccos(x1) + r2**2 * np.arccos(x2) - 0.5 * np.sqrt(max(k, 0.0))
    union = a1 + a2 - inter
    return float(inter / union) if union > 0 else 0.0


def best_iou(centers: np.ndarray, radii: np.ndarray, region_center: np.ndarray, region_radius: float) -> float:
    """IoU of the best-matching node (Table 9) with a disc region; nodes (n, 2)."""
    if centers.shape[1] != 2:
        raise InvalidInputError("best_iou is exact for 2-D nodes only")
    return max((disc_iou(c, r, region_center, region_radius) for c, r in zip(centers, radii)), default=0.0)
