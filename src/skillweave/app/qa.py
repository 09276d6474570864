"""Visual Q&A about node salience (§5.3.2 option 2) with a person as the :class:`SalienceOracle`.

The nodes are built from the recorded demonstrations exactly as Algorithm 1 builds them. Questions go
smallest-volume first (tight nodes are where demonstrations agree — the likeliest salient ones, and the
quickest to judge). For each question ``sample_limited_exp`` draws the states the person sees, drawn as
dots inside the node's region on the map. The answers feed ``salience_by_query`` through
:class:`PersonAnswers`; nodes answered "not salient" leave the candidate set and the task graph is
re-pruned over the remaining nodes with the demonstrations' node sequences (Fig 33).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.files import write_atomic
from skillweave.core.validation import InvalidInputError
from skillweave.data.recorder import load_episodes
from skillweave.envs.navigation2d import NavigationTask
from skillweave.interact.nodes import NodeConfig, NodeGraph, NodeSet
from skillweave.interact.salience import salience_by_query, sample_limited_exp
from skillweave.tasks.navigation2d import MAPS

from .teleop import demonstration_from_episode

ANSWERS_FILE = "qa_answers.json"


class PersonAnswers:
    """:class:`~skillweave.interact.salience.SalienceOracle` backed by a person's answers.

    Unanswered nodes count as salient: a node stays a candidate until someone says it is not needed.
    """

    def __init__(self, answers: dict[int, bool]):
        self.answers = answers
        self.n_questions = 0

    def is_salient(self, node_index: int, samples: np.ndarray) -> bool:
        self.n_questions += 1
        return self.answers.get(node_index, True)


class QASession:
    """Nodes of the recorded set, the person's answers, and the pruned graph over the salient candidates."""

    def __init__(self, data_dir: Path, nodes: NodeConfig | None = None, n_samples: int = 20, seed: int = 0):
        self.data_dir = Path(data_dir)
        self.node_config = nodes or NodeConfig(stride=3)
        self.n_samples = int(n_samples)
        self.seed = int(seed)
        self.nodes: NodeSet | None = None
        self.demo_states: list[np.ndarray] = []
        self.answers: dict[int, bool] = {}
        self.samples: dict[int, np.ndarray] = {}
        self.task = NavigationTask()

    def build(self) -> None:
        """(Re)build the nodes from every recorded navigation episode; keeps saved answers if they still fit."""
        eps = [e for e in load_episodes(self.data_dir) if e.metadata.get("task") == "navigation2d"]
        if not eps:
            raise InvalidInputError("no recorded navigation demonstrations yet: record some on the Teleoperate page")
        self.demo_states = [MAPS.node_state(demonstration_from_episode(e).observations) for e in eps]
        self.nodes = NodeSet.from_demonstrations(self.demo_states, self.node_config)
        rng = np.random.default_rng(self.seed)
        self.samples = {i: sample_limited_exp(n.center, n.radius, self.n_samples, rng)
                        for i, n in enumerate(self.nodes.nodes)}
        saved = self._load_answers()
        self.answers = saved if saved is not None else {}

    def _answers_path(self) -> Path:
        return self.data_dir / ANSWERS_FILE

    def _load_answers(self) -> dict[int, bool] | None:
        p = self._answers_path()
        if not p.is_file() or self.nodes is None:
            return None
        d = json.loads(p.read_text())
        if d.get("n_nodes") != len(self.nodes) or d.get("n_demos") != self.nodes.n_demos:
            return None  # answers were about another node set
        return {int(k): bool(v) for k, v in d["answers"].items()}

    def _save_answers(self) -> None:
        """Atomic write: a crash leaves the previous answers, never a torn file."""
        assert self.nodes is not None
        write_atomic(self._answers_path(), json.dumps({"n_nodes": len(self.nodes), "n_demos": self.nodes.n_demos,
                                                       "answers": {str(k): v for k, v in self.answers.items()}}))

    @property
    def order(self) -> list[int]:
        """Node indices, smallest volume (radius) first."""
        assert self.nodes is not None
        return [int(i) for i in np.argsort(self.nodes.radii, kind="stable")]

    def answer(self, node: int, salient: bool) -> None:
        if self.nodes is None:
            raise InvalidInputError("no node set: build it from the recorded demonstrations first")
        if not 0 <= node < len(self.nodes):
            raise InvalidInputError(f"node must be in 0..{len(self.nodes) - 1}, got {node}")
        self.answers[node] = bool(salient)
        self._save_answers()

    def salient(self) -> np.ndarray:
        """Candidate flags from the salience module with the person as oracle, shape (n_nodes,)."""
        assert self.nodes is not None
        oracle = PersonAnswers(self.answers)
        rng = np.random.default_rng(self.seed)
        return salience_by_query(self.nodes.centers, self.nodes.radii, oracle, 1, rng)

    def graph(self, keep: np.ndarray) -> list[list[int]]:
        """Edges (original node indices) of the graph pruned over the kept nodes."""
        assert self.nodes is not None
        idx = np.flatnonzero(keep)
        if idx.size == 0:
            return []
        sub = NodeSet(config=self.nodes.config, nodes=[self.nodes.nodes[i] for i in idx], n_demos=self.nodes.n_demos)
        g = NodeGraph(len(sub))
        g.prune([sub.assign(s) for s in self.demo_states])
        return [[int(idx[a]), int(idx[b])] for a, b in np.argwhere(np.triu(g.adjacency))]

    def state(self) -> dict[str, Any]:
        if self.nodes is None:
            return {"built": False}
        keep = self.salient()
        unanswered = [i for i in self.order if i not in self.answers]
        q = unanswered[0] if unanswered else None
        return {
            "built": True,
            "n_demos": self.nodes.n_demos,
            "n_nodes": len(self.nodes),
            "n_candidates": int(keep.sum()),
            "n_answered": len(self.answers),
            "nodes": [{"index": i, "center": n.center.tolist(), "radius": float(n.radius),
                       "answer": self.answers.get(i), "candidate": bool(keep[i])}
                      for i, n in enumerate(self.nodes.nodes)],
            "order": self.order,
            "edges": self.graph(keep),
            "question": None if q is None else {"node": q, "samples": self.samples[q].tolist()},
            "demos": [s[::2].tolist() for s in self.demo_states],
            "bounds": [list(b) for b in self.task.bounds],
            "targets": self.task.targets.tolist(),
            "target_radius": float(self.task.radius),
        }
