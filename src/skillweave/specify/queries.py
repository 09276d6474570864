"""Isolating queries: paths the learner asks the user to label, one item at a time (§4.8.3 follow-up).

Why: with a few random demonstrations per scene an item that does not matter can co-occur with one that
does. On the tabletop the items crowd the start-goal diagonal, so a normal user's paths near a plate
often pass a glass too: 39-74 % of such paths are valid in the reproduction's 10 training sets, where the
plate alone would make all of them valid. The surrogate learns that correlation and the causal analysis (Eq. 13)
duly reports a plate link the user never meant. The remedy a user would choose is to ask: "is this path
over the plate, and clear of everything else, all right?". Optionally each query comes with a partner
path that keeps clear of every item (measured: no better on the tabletop, so off by default).

The learner proposes control points z_θ (the robot can show the executable Bézier path); the user labels
them by their own rule; the labelled queries extend the demonstrations (:meth:`SpecificationData.extend`).
Only symbols (the object detector's output) are used, never the rule. :func:`near_item_overlap` audits
a user's demonstrations for such co-occurrences before (or instead of) asking.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path
from skillweave.specify.scenes import ITEM_TYPES, Scene, symbol_distance

if TYPE_CHECKING:  # the audit reads any SpecificationData; importing it at run time would pull in torch
    from skillweave.specify.model import SpecificationData
    from skillweave.specify.tabletop import TabletopSplit


@dataclass(frozen=True)
class QueryConfig:
    """How queries are chosen (distances in table units).

    Attributes:
        per_item: paths passing each item type present in a scene (fewer if none is found).
        near: a query path passes within this distance of its item.
        clear: ... and keeps at least this distance from every item of another type.
        partners: add one path clear (by ``clear``) of every item per query path.
        candidates: random control points tried per scene, uniform in [z_low, z_high]².
    """

    per_item: int = 2
    near: float = 0.02
    clear: float = 0.08
    partners: bool = False
    candidates: int = 512
    z_low: float = 0.0
    z_high: float = 1.0
    n_points: int = 120

    def __post_init__(self) -> None:
        if self.per_item < 1 or self.candidates < 1 or self.n_points < 2:
            raise InvalidInputError("per_item, candidates must be ≥ 1 and n_points ≥ 2")
        if not (0 <= self.near < self.clear):
            raise InvalidInputError(f"need 0 ≤ near < clear, got near={self.near}, clear={self.clear}")
        if not self.z_low < self.z_high:
            raise InvalidInputError(f"need z_low < z_high, got {self.z_low}, {self.z_high}")


@dataclass
class Queries:
    """Proposed paths: which scene, control point and queried item (``None`` for a partner).

    Attributes:
        scene: int array, shape (n,); z: array, shape (n, 2); item: list of n item types or None.
    """

    scene: np.ndarray
    z: np.ndarray
    item: list[str | None]

    def __len__(self) -> int:
        return len(self.scene)


def isolating_queries(scenes: Sequence[Scene], rng: np.random.Generator, cfg: QueryConfig | None = None,
                      item_types: Sequence[str] = ITEM_TYPES, which: Sequence[int] | None = None) -> Queries:
    """For each scene in ``which`` (default all) and each item type present, up to ``per_item`` paths that
    pass that type's items and keep clear of the others, plus as many partners clear of all items.

    Returns:
        :class:`Queries`, in scene order.
    """
    cfg = cfg or QueryConfig()
    unknown = set(item_types) - set(ITEM_TYPES)
    if unknown:
        raise InvalidInputError(f"unknown item type(s) {sorted(unknown)}; known: {', '.join(ITEM_TYPES)}")
    idx = range(len(scenes)) if which is None else which
    out_s: list[int] = []
    out_z: list[np.ndarray] = []
    out_item: list[str | None] = []
    for i in idx:
        sc = scenes[i]
        if not sc.symbols:
            continue
        z = rng.uniform(cfg.z_low, cfg.z_high, size=(cfg.candidates, 2))
        paths = bezier_path(z, sc.start, sc.goal, cfg.n_points)
        d = symbol_distance(paths, sc.symbols).min(axis=1)  # (candidates, n_symbols)
        types = np.array([s.type for s in sc.symbols])
        free = np.flatnonzero(d.min(axis=1) >= cfg.clear)
        used = 0
        for o in item_types:
            mine = types == o
            if not mine.any():
                continue
            others = d[:, ~mine].min(axis=1) if (~mine).any() else np.full(len(z), np.inf)
            hit = np.flatnonzero((d[:, mine].min(axis=1) <= cfg.near) & (others >= cfg.clear))[: cfg.per_item]
            out_s += [i] * len(hit)
            out_z += list(z[hit])
            out_item += [o] * len(hit)
            if cfg.partners:
                mate = free[used:used + len(hit)]
                used += len(mate)
                out_s += [i] * len(mate)
                out_z += list(z[mate])
                out_item += [None] * len(mate)
    return Queries(np.array(out_s, int), np.array(out_z, float).reshape(-1, 2), out_item)


def near_item_overlap(scenes: Sequence[Scene], data: SpecificationData, near: float = 0.04,
                      item_types: Sequence[str] = ITEM_TYPES, n_points: int = 120) -> dict:
    """How the demonstrations near each item type are labelled, and which other item types they also pass.

    A causal link (Eq. 13) from a surrogate trained on these demonstrations is only as good as the data
    separate the items: if most paths near a plate also pass a glass, a surrogate can blame either.

    Args:
        scenes: the symbols of every image in ``data`` (``data.scene`` indexes them).
        data: demonstrations (control points, labels, user types).
        near: a path "passes" an item within this distance of it (table units).

    Returns:
        {user_type: {item: {"n": paths near it, "valid": their valid fraction (None if n = 0),
        "also_near": {other item: fraction of those paths that also pass it (None if n = 0)}}}}
    """
    if len(data.images) != len(scenes):
        raise InvalidInputError(f"need one scene of symbols per image: {len(scenes)} scenes, {len(data.images)} images")
    if near < 0:
        raise InvalidInputError(f"near must be a distance >= 0, got {near}")
    passes = np.zeros((len(data.z), len(item_types)), bool)  # (paths, item types): passes one within near
    for i, sc in enumerate(scenes):
        rows = np.flatnonzero(data.scene == i)
        if not len(rows) or not sc.symbols:
            continue
        d = symbol_distance(bezier_path(data.z[rows], sc.start, sc.goal, n_points), sc.symbols).min(axis=1)
        kinds = np.array([s.type for s in sc.symbols])
        for k, o in enumerate(item_types):
            if (kinds == o).any():
                passes[rows, k] = d[:, kinds == o].min(axis=1) <= near
    user_type, valid = np.array(data.user_type), np.asarray(data.valid, bool)
    out: dict = {}
    for t in sorted(set(data.user_type)):
        out[t] = {}
        for k, o in enumerate(item_types):
            sel = (user_type == t) & passes[:, k]
            n = int(sel.sum())
            out[t][o] = {"n": n, "valid": float(valid[sel].mean()) if n else None,
                         "also_near": {q: float(passes[sel, m].mean()) if n else None
                                       for m, q in enumerate(item_types) if q != o}}
    return out


def answer_queries(train: TabletopSplit, rng: np.random.Generator, cfg: QueryConfig | None = None
                   ) -> tuple[SpecificationData, dict]:
    """Isolating queries on every training scene, labelled by that scene's simulated user (its true rule,
    ``specify.demonstrators.z_valid``): the demonstrations extended by the answers, and a summary
    (``n`` queries, ``n_demonstrations``, the settings, the valid fraction per user type)."""
    from skillweave.specify.demonstrators import USER_TYPES, z_valid

    cfg = cfg or QueryConfig()
    q = isolating_queries(train.scenes, rng, cfg)
    types = [train.user_type[i] for i in q.scene]
    valid = [bool(z_valid(z, train.scenes[i], t)[0]) for z, i, t in zip(q.z, q.scene, types)]
    asked = {"n": len(q), "n_demonstrations": int(sum(len(v) for v in train.valid)), "settings": asdict(cfg),
             "valid_fraction": {t: float(np.mean([v for v, tt in zip(valid, types) if tt == t]))
                                for t in USER_TYPES}}
    return train.all().extend(q.scene, q.z, valid, types), asked
