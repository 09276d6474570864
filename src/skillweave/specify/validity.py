"""The adapter from a composer's planning states to what a specification model judges.

A :class:`~skillweave.specify.model.SpecificationModel` predicts p(valid | I, z_θ, s): a scene *image* I, a
*whole trajectory* from the table's start to its goal (through its Bézier control point z_θ = Bz(path))
and a user type s. A composer has planning *states* (vectors) and, per skill, predicted *paths* of them.
:class:`PathValidity` bridges the two:

- ``table_xy`` maps planning states (..., d) to table points (..., 2) (default: two of their columns, with
  an optional affine map from robot coordinates to table units);
- a partial path (where a skill goes from here) is completed into a start → goal trajectory: the model's
  start, then the path, then the goal, joined by straight segments — i.e. it judges "go there by this skill,
  then straight on", the family of single-bend trajectories the model was trained on;
- the completed trajectory is fitted by Bz and judged for one user type in the current scene image.

It is used as a goal-scorer term (:class:`skillweave.scoring.SpecificationTerm`, states → p(valid) of
start → state → goal) and as an initiation constraint (:class:`skillweave.skills.SpecificationGuard`, a
skill's predicted path → p(valid)).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import fit_control_points
from skillweave.specify.model import SpecificationModel


class PathValidity:
    """p(valid) of planning-state paths for one user type in one scene.

    Args:
        model: a fitted specification model.
        image: the scene, array (H, W, 3) (uint8 or [0, 1]); change it with :meth:`set_scene`.
        user_type: a type name of the model (or blend weights).
        table_xy: planning states (..., d) → table points (..., 2); default: columns ``dims``.
        dims: the planning-state columns holding the table position (when ``table_xy`` is None).
        scale / offset: table point = state[dims] * scale + offset (robot units → table units).
        margin: > 0: also judge the two copies of every table path bowed sideways by up to ``margin`` (table
            units, most at the middle, none at the ends) and return the least p(valid) of the three — a
            safety margin where the model's boundary is uncertain (e.g. a demonstrator that never shows
            borderline examples); 0: the path alone.
    """

    def __init__(self, model: SpecificationModel, image: np.ndarray, user_type: str | dict[str, float],
                 table_xy: Callable[[np.ndarray], np.ndarray] | None = None, dims: tuple[int, int] = (0, 1),
                 scale: float | np.ndarray = 1.0, offset: float | np.ndarray = 0.0, margin: float = 0.0) -> None:
        if not margin >= 0:
            raise InvalidInputError(f"PathValidity: margin must be >= 0 (table units), got {margin}")
        self.margin = float(margin)
        model.type_vector(user_type)  # unknown types fail here, not at the first decision
        self.model, self.user_type = model, user_type
        self.dims, self.scale, self.offset = list(dims), np.asarray(scale, float), np.asarray(offset, float)
        self._table_xy = table_xy
        self.start = np.asarray(model.cfg.start, float)
        self.goal = np.asarray(model.cfg.goal, float)
        self.set_scene(image)

    def set_scene(self, image: np.ndarray) -> None:
        """The scene image the next judgements read (e.g. the camera view at the episode's start)."""
        img = np.asarray(image)
        if img.ndim != 3 or img.shape[-1] != 3:
            raise InvalidInputError(f"PathValidity: the scene must be one image (H, W, 3), got {img.shape}")
        self.image = img

    def table_xy(self, states: np.ndarray) -> np.ndarray:
        """Planning states (..., d) → table points (..., 2)."""
        s = np.asarray(states, float)
        if self._table_xy is not None:
            return np.asarray(self._table_xy(s), float)
        return s[..., self.dims] * self.scale + self.offset

    def complete(self, path_xy: np.ndarray) -> np.ndarray:
        """A table path (T, 2) → a start → goal trajectory (≥ 3 points): start, the path, goal, joined by
        straight segments of the path's own point spacing."""
        p = np.asarray(path_xy, float).reshape(-1, 2)
        step = float(np.median(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0
        step = max(step, 0.02)
        parts = [_segment(self.start, p[0], step), p, _segment(p[-1], self.goal, step)[1:]]
        return np.concatenate(parts)

    def proba_paths(self, paths: np.ndarray) -> np.ndarray:
        """Planning-state paths (N, T, d) → (N,) p(valid) of start → path → goal."""
        xy = self.table_xy(np.asarray(paths, float))
        if xy.ndim != 3 or xy.shape[-1] != 2:
            raise InvalidInputError(f"PathValidity: paths must map to (N, T, 2) table points, got {xy.shape}")
        trajs = [self.complete(p) for p in xy]
        if self.margin > 0:
            trajs = trajs + [_bow(t, self.margin) for t in trajs] + [_bow(t, -self.margin) for t in trajs]
        z = fit_control_points(trajs, self.start, self.goal, tol=1e-6)
        p = self.model.predict_proba(self.image, z, self.user_type)
        return p.reshape(-1, len(xy)).min(axis=0) if self.margin > 0 else p

    def proba_states(self, states: np.ndarray) -> np.ndarray:
        """Planning states (N, d) → (N,) p(valid) of start → state → goal."""
        s = np.asarray(states, float)
        return self.proba_paths(s.reshape(len(s), 1, -1))


def _segment(a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """Points from a to b (both included), about ``step`` apart."""
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a)


def _bow(path: np.ndarray, amount: float) -> np.ndarray:
    """``path`` (T, 2) shifted along its left normals by ``amount`` · sin(π · arc-length fraction)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = float(seg.sum())
    if total <= 0:
        return path.copy()
    frac = np.concatenate([[0.0], np.cumsum(seg)]) / total
    d = np.gradient(path, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], -1) / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return path + amount * np.sin(np.pi * frac)[:, None] * n
