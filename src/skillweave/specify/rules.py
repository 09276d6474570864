"""Rule parameterisation with CP-SAT (§4.6, Eq. 14, Table 5, Fig 31), cost map and planning.

Eq. 14 as read in THESIS-NOTES: for a point p_i and objects k with distance d_ik = ‖p_i − p_obj-k‖
(integer pixels),
    f(p_i) = ∞                    if d_ik ≤ T_min for some k (collision),
           = Σ_k d_ik [d_ik ≤ T_min + T_k]   (inside object k's region of influence),
           = 0                    otherwise,
and a trajectory is valid iff Σ_i f(p_i) < F_max (F_max, the attention buffer, is given). Points
inside several regions pay each of them. Unknowns: integer T_min, T_1..T_K ≥ 0 (pixels).

CP-SAT model: with R_k = T_min + T_k, the penalty of trajectory j from object k is a step function
P_jk(R_k) = Σ_i d_ijk [d_ijk ≤ R_k]; it is tabulated over R_k ∈ [0, R_max] and linked with one element
constraint, exactly equivalent to channelling every point but far smaller. Valid j: T_min < min d_j
and Σ_k P_jk ≤ F_max − 1. Invalid j: T_min ≥ min d_j (collision) or Σ_k P_jk ≥ F_max. Each example
carries an assumption literal, so an infeasible set of examples is reported as the examples that
conflict (a CP-SAT infeasibility core).

On the tabletop scenes (:func:`fit_scene_rules`, :class:`RuleValidity`) the objects vary per scene, so the
thresholds belong to item *types* (plate, bowl, glass, cutlery) and are shared by every scene; distances are to
the item's extent in thousandths of a table width. :class:`RuleValidity` makes an envelope a hard constraint.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from ortools.sat.python import cp_model

from skillweave.core.validation import InvalidInputError, check_finite
from skillweave.specify.demonstrators import densify
from skillweave.specify.scenes import ITEM_TYPES, Scene, symbol_distance


class InfeasibleRulesError(InvalidInputError):
    """No thresholds explain the labelled examples; ``conflict`` lists example indices that clash."""

    def __init__(self, conflict: list[int], labels: Sequence[bool]) -> None:
        self.conflict = conflict
        desc = ", ".join(f"#{i} ({'valid' if labels[i] else 'invalid'})" for i in conflict)
        super().__init__(
            f"no thresholds (T_min, T_object-k) satisfy Eq. 14 for all examples; these examples conflict: "
            f"{desc}. Check their labels or the objects' positions, or drop one of them"
        )


@dataclass(frozen=True)
class RuleConfig:
    """Search bounds (pixels), solver limits.

    ``work_limit``: CP-SAT's deterministic time limit (its own work units, not wall-clock seconds), so a
    solve ends at the same point however loaded the machine is; with one worker the search is then
    deterministic, and the same examples give the same envelope everywhere.
    """

    r_max: int = 250
    work_limit: float = 10.0
    workers: int = 1


@dataclass
class Envelope:
    """Per-threshold envelope and the two L_T-optimal solutions.

    ``bounds[name] = (min, max)`` over all feasible parameters (each threshold optimised on its own);
    ``lt_min`` / ``lt_max``: thresholds of the solutions minimising / maximising L_T (Table 5).
    Names: ``"T_min"`` and ``"R_k"`` = T_min + T_object-k for k = 1..K.
    """

    bounds: dict[str, tuple[int, int]]
    lt_min: dict[str, int]
    lt_max: dict[str, int]
    solve_times_s: list[float] = field(default_factory=list)


def distances(trajectories: Sequence[np.ndarray], objects: np.ndarray) -> list[np.ndarray]:
    """Integer pixel distances of every point to every object: list of int arrays, shape (T_j, K)."""
    objs = check_finite(objects, "objects")
    if objs.ndim != 2 or objs.shape[1] != 2:
        raise InvalidInputError(f"objects must have shape (K, 2), got {objs.shape}")
    out = []
    for j, tr in enumerate(trajectories):
        pts = check_finite(tr, f"trajectory {j}")
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise InvalidInputError(f"trajectory {j} must have shape (T >= 2, 2), got {pts.shape}")
        out.append(np.rint(np.linalg.norm(pts[:, None] - objs[None], axis=-1)).astype(int))
    return out


def penalty(dist: np.ndarray, t_min: float, radii: np.ndarray) -> float:
    """Σ_i f(p_i) of Eq. 14 for one trajectory's distances, shape (T, K); inf on collision."""
    if (dist <= t_min).any():
        return float("inf")
    return float((dist * (dist <= np.asarray(radii)[None])).sum())


def is_valid(dist: np.ndarray, t_min: float, radii: np.ndarray, f_max: float) -> bool:
    """The rule's verdict: penalty < F_max."""
    return penalty(dist, t_min, radii) < f_max


class RuleFitter:
    """CP-SAT over (T_min, T_1..T_K) for labelled examples of one participant."""

    def __init__(self, dists: list[np.ndarray], valid: Sequence[bool], f_max: int,
                 cfg: RuleConfig | None = None) -> None:
        if len(dists) != len(valid) or not dists:
            raise InvalidInputError(f"need one label per trajectory (got {len(dists)} trajectories, "
                                    f"{len(valid)} labels), at least one")
        self.dists, self.valid, self.f_max = dists, [bool(v) for v in valid], int(f_max)
        self.cfg = cfg or RuleConfig()
        self.k = dists[0].shape[1]

    def _build(self) -> tuple[cp_model.CpModel, cp_model.IntVar, list, list]:
        m = cp_model.CpModel()
        r_max = self.cfg.r_max
        t_min = m.NewIntVar(0, r_max, "T_min")
        t_obj = [m.NewIntVar(0, r_max, f"T_object_{k + 1}") for k in range(self.k)]
        radii = [m.NewIntVar(0, r_max, f"R_{k + 1}") for k in range(self.k)]
        for k in range(self.k):
            m.Add(radii[k] == t_min + t_obj[k])
        grid = np.arange(r_max + 1)
        lits = []
        for j, (d, v) in enumerate(zip(self.dists, self.valid)):
            a = m.NewBoolVar(f"example_{j}")
            lits.append(a)
            pens = []
            for k in range(self.k):
                dk = np.sort(d[:, k])
                cums = np.concatenate([[0], np.cumsum(dk)])
                table = cums[np.searchsorted(dk, grid, side="right")]
                pk = m.NewIntVar(0, int(table[-1]), f"P_{j}_{k}")
                m.AddElement(radii[k], [int(x) for x in table], pk)
                pens.append(pk)
            dmin = int(d.min())
            if v:
                m.Add(t_min <= dmin - 1).OnlyEnforceIf(a)
                m.Add(sum(pens) <= self.f_max - 1).OnlyEnforceIf(a)
            else:
                hit = m.NewBoolVar(f"collide_{j}")
                m.Add(t_min >= dmin).OnlyEnforceIf([a, hit])
                m.Add(sum(pens) >= self.f_max).OnlyEnforceIf([a, hit.Not()])
        return m, t_min, radii, lits

    def _solver(self) -> cp_model.CpSolver:
        s = cp_model.CpSolver()
        s.parameters.max_deterministic_time = self.cfg.work_limit
        s.parameters.num_workers = self.cfg.workers
        return s

    def check(self) -> float:
        """Raise :class:`InfeasibleRulesError` naming conflicting examples; returns solve time (s).

        Solves once with every example enforced (fast); only if that is infeasible, solves again with
        one assumption literal per example to extract the conflicting subset.
        """
        m, _, _, lits = self._build()
        for a in lits:
            m.Add(a == 1)
        s = self._solver()
        t0 = time.perf_counter()
        status = s.Solve(m)
        dt = time.perf_counter() - t0
        if status in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            return dt
        if status != cp_model.INFEASIBLE:
            raise RuntimeError(f"CP-SAT returned {s.StatusName(status)} within work limit {self.cfg.work_limit}")
        m, _, _, lits = self._build()
        m.AddAssumptions(lits)
        s = self._solver()
        status = s.Solve(m)
        idx = {lit.Index(): j for j, lit in enumerate(lits)}
        core = sorted(idx[i] for i in s.SufficientAssumptionsForInfeasibility() if i in idx)
        raise InfeasibleRulesError(core or list(range(len(lits))), self.valid)

    def _optimise(self, objective: str, sense: str) -> tuple[dict[str, int], float]:
        m, t_min, radii, lits = self._build()
        for a in lits:
            m.Add(a == 1)
        terms = {"T_min": t_min, **{f"R_{k + 1}": r for k, r in enumerate(radii)}}
        if objective == "L_T":  # Σ_k T_k + T_min = Σ_k R_k − (K − 1) T_min
            expr = sum(radii) - (self.k - 1) * t_min
        else:
            expr = terms[objective]
        (m.Minimize if sense == "min" else m.Maximize)(expr)
        s = self._solver()
        t0 = time.perf_counter()
        status = s.Solve(m)
        dt = time.perf_counter() - t0
        if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            raise RuntimeError(f"CP-SAT returned {s.StatusName(status)} for {sense} {objective}")
        return {n: int(s.Value(v)) for n, v in terms.items()}, dt

    def envelope(self) -> Envelope:
        """Feasibility check, then L_T min/max and each threshold's own min/max."""
        times = [self.check()]
        lt_min, dt1 = self._optimise("L_T", "min")
        lt_max, dt2 = self._optimise("L_T", "max")
        times += [dt1, dt2]
        bounds = {}
        for name in lt_min:
            lo, d1 = self._optimise(name, "min")
            hi, d2 = self._optimise(name, "max")
            bounds[name] = (lo[name], hi[name])
            times += [d1, d2]
        return Envelope(bounds, lt_min, lt_max, times)


def cost_map(shape: tuple[int, int], objects: np.ndarray, t_min: float, radii: np.ndarray) -> np.ndarray:
    """Eq. 14 as a per-pixel cost, shape (H, W): inf within T_min, Σ_k d_k inside regions, else 0."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    d = np.rint(np.hypot(xx[..., None] - objects[:, 0], yy[..., None] - objects[:, 1]))
    cost = (d * (d <= np.asarray(radii))).sum(-1)
    cost[(d <= t_min).any(-1)] = np.inf
    return cost


def plan_path(cost: np.ndarray, start: tuple[int, int], goal: tuple[int, int], weight: float = 1.0
              ) -> np.ndarray:
    """Cheapest 8-connected pixel path under step length × (1 + weight · cost); array, shape (T, 2) (x, y).

    Raises InvalidInputError if start or goal lies in an infinite-cost cell or no path exists.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    h, w = cost.shape
    for name, (x, y) in (("start", start), ("goal", goal)):
        if not (0 <= x < w and 0 <= y < h) or not np.isfinite(cost[y, x]):
            raise InvalidInputError(f"{name} {(x, y)} is outside the map or inside a forbidden (T_min) region")
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    node_cost = 1.0 + weight * cost
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = idx[max(0, -dy): h - max(0, dy), max(0, -dx): w - max(0, dx)]
        b = idx[max(0, dy): h - max(0, -dy) or h, max(0, dx): w - max(0, -dx) or w]
        ca = node_cost.ravel()[a.ravel()]
        cb = node_cost.ravel()[b.ravel()]
        length = np.hypot(dx, dy)
        wgt = 0.5 * length * (ca + cb)
        ok = np.isfinite(wgt)
        rows += [a.ravel()[ok], b.ravel()[ok]]
        cols += [b.ravel()[ok], a.ravel()[ok]]
        vals += [wgt[ok], wgt[ok]]
    graph = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w))
    s, g = idx[start[1], start[0]], idx[goal[1], goal[0]]
    dist, pred = dijkstra(graph.tocsr(), indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        raise InvalidInputError("no path from start to goal avoids the forbidden regions")
    path = [g]
    while path[-1] != s:
        path.append(pred[path[-1]])
    path = np.array(path[::-1])
    return np.stack([path % w, path // w], axis=-1).astype(float)


# -- Eq. 14 on the tabletop scenes: one threshold per item *type*, shared across scenes ---------------------
RULE_UNITS = 1000  # rule distances in thousandths of a table width: integers, as CP-SAT needs


def type_distances(path_xy: np.ndarray, scene: Scene, r_max: int = RuleConfig.r_max, nearest: bool = False
                   ) -> np.ndarray:
    """Integer distances (:data:`RULE_UNITS`) of a densified table path to every item's extent, one column
    per item type of :data:`~skillweave.specify.scenes.ITEM_TYPES`, plus one; shape (T · m, K), where the m items of a
    type are stacked as row blocks and a type with fewer items (or none) is padded with ``r_max + 1`` (never
    inside a region, never a collision), so :class:`RuleFitter` ties each type's threshold across scenes.
    ``nearest``: only the nearest point per type, shape (1, K) — the same verdict for F_max = 1, where a single
    point inside a region already invalidates (every distance is ≥ 1), and a far smaller CP-SAT model."""
    pts = densify(check_finite(path_xy, "path"))
    by_type = [[s for s in scene.symbols if s.type == t] for t in ITEM_TYPES]
    m = max(1, max(len(b) for b in by_type))
    out = np.full((len(pts) * m, len(ITEM_TYPES)), r_max + 1, int)
    for k, syms in enumerate(by_type):
        if syms:
            # + 1: a point on an item is at 1, so T_min = 0 allows touching items (a rule may ignore a type)
            d = np.rint(symbol_distance(pts, syms) * RULE_UNITS).astype(int) + 1  # (T, n_k)
            out[: len(pts) * len(syms), k] = np.minimum(d.T.reshape(-1), r_max + 1)
    return out.min(0, keepdims=True) if nearest else out


def fit_scene_rules(trajectories: Sequence[np.ndarray], scenes: Sequence[Scene], valid: Sequence[bool],
                    f_max: int = 1, cfg: RuleConfig | None = None) -> Envelope:
    """The CP-SAT envelope of Eq. 14 with per-item-type thresholds from labelled tabletop demonstrations
    (one scene per trajectory). Raises :class:`InfeasibleRulesError` when no thresholds explain the labels
    (e.g. a rule about path length, which Eq. 14 cannot express)."""
    cfg = cfg or RuleConfig()
    if not len(trajectories) == len(scenes) == len(valid):
        raise InvalidInputError(f"fit_scene_rules needs one scene and label per trajectory, got "
                                f"{len(trajectories)}, {len(scenes)}, {len(valid)}")
    dists = [type_distances(t, s, cfg.r_max, nearest=f_max == 1) for t, s in zip(trajectories, scenes)]
    return RuleFitter(dists, valid, f_max, cfg).envelope()


class RuleValidity:
    """A CP-SAT rule envelope as a hard constraint on planning-state paths (the ``proba_paths`` interface of
    :class:`~skillweave.specify.validity.PathValidity`, returning 1.0 for admissible and 0.0 otherwise).

    ``point="upper"`` judges with every threshold at its envelope maximum: the strictest rule consistent with
    the labels. Eq. 14's verdict is monotone in every threshold, so a path admissible there is valid under
    every feasible parameterisation. ``"mid"``: the middle of each threshold's interval.

    Args:
        envelope: from :func:`fit_scene_rules`.
        f_max: F_max of the fit.
        dims: the planning-state columns holding the table position.
    """

    def __init__(self, envelope: Envelope, f_max: int = 1, point: str = "upper", dims: tuple[int, int] = (0, 1)
                 ) -> None:
        if point not in ("upper", "mid"):
            raise InvalidInputError(f"RuleValidity: point must be 'upper' or 'mid', got {point!r}")
        b = envelope.bounds
        pick = (lambda n: b[n][1]) if point == "upper" else (lambda n: 0.5 * (b[n][0] + b[n][1]))
        self.t_min = float(pick("T_min"))
        self.radii = np.array([max(float(pick(f"R_{k + 1}")), self.t_min) for k in range(len(ITEM_TYPES))])
        self.f_max, self.dims, self.scene = f_max, list(dims), None

    def set_scene(self, scene: Scene) -> None:
        """The detected items the next judgements read."""
        self.scene = scene

    def proba_paths(self, paths: np.ndarray) -> np.ndarray:
        """Planning-state paths (N, T, d) → (N,) 1.0 where start → path → goal satisfies the rule, else 0.0."""
        if self.scene is None:
            raise InvalidInputError("RuleValidity: call set_scene(scene) before judging paths")
        out = []
        for p in np.asarray(paths, float):
            xy = np.concatenate([self.scene.start[None], p[:, self.dims], self.scene.goal[None]])
            d = type_distances(xy, self.scene, nearest=self.f_max == 1)
            out.append(float(is_valid(d, self.t_min, self.radii, self.f_max)))
        return np.array(out)
