"""Quadratic Bézier trajectory parameterisation (§4.7.1): z_θ ∈ R² is the middle control point.

B(t) = (1 − t)² p_init + 2t(1 − t) z_θ + t² p_f. ``fit_control_point`` is Bz (a point sequence of any
length → z_θ, least squares with chord-length parameters), ``bezier_path`` is Bz⁻¹ (z_θ → an
executable point sequence).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skillweave.core.validation import InvalidInputError, check_finite


def bezier_path(z: np.ndarray, start: np.ndarray, goal: np.ndarray, n_points: int = 50) -> np.ndarray:
    """Points of the quadratic Bézier curve(s) with middle control point ``z``.

    Args:
        z: array, shape (2,) or (batch, 2), control points.
        start, goal: array, shape (2,), fixed end points.
        n_points: samples per curve, t uniform in [0, 1].

    Returns:
        array, shape (n_points, 2) or (batch, n_points, 2).
    """
    z = np.asarray(z, dtype=np.float64)
    t = np.linspace(0.0, 1.0, n_points)[:, None]
    a = (1 - t) ** 2 * np.asarray(start, dtype=np.float64) + t**2 * np.asarray(goal, dtype=np.float64)
    b = 2 * t * (1 - t)
    return a + b * z[..., None, :]


def check_trajectory(
    points: np.ndarray, start: np.ndarray, goal: np.ndarray, tol: float, what: str = "trajectory"
) -> np.ndarray:
    """Validate a point sequence: shape (T, 2) with T ≥ 3, finite, starting at ``start`` and ending at ``goal``."""
    pts = check_finite(points, what)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise InvalidInputError(f"{what} must be a point sequence of shape (T >= 3, 2), got {pts.shape}")
    for name, idx, target in (("start", 0, start), ("end", -1, goal)):
        err = float(np.linalg.norm(pts[idx] - np.asarray(target)))
        if err > tol:
            raise InvalidInputError(
                f"{what} must {name} at {np.round(target, 4).tolist()} (the scene's "
                f"{'start' if idx == 0 else 'goal'}), but its {name} point is {np.round(pts[idx], 4).tolist()} "
                f"({err:.4f} away, tolerance {tol}); trim or re-record it"
            )
    return pts


def fit_control_point(
    points: np.ndarray, start: np.ndarray, goal: np.ndarray, tol: float = 0.02, n_refine: int = 15,
    ridge: float = 1e-3,
) -> np.ndarray:
    """Least-squares middle control point of one point sequence (Bz).

    Args:
        points: array, shape (T, 2), T ≥ 3, from ``start`` to ``goal`` (checked within ``tol``).
        start, goal: array, shape (2,).
        tol: allowed distance of the first/last point from start/goal.
        n_refine: Gauss-Newton rounds after the chord-length start.
        ridge: weight (relative) of the pull of z_θ's along-line component to the midpoint.

    Returns:
        array, shape (2,): z_θ minimising Σ_i ‖p_i − B(t_i; z)‖² (+ the ridge), alternating the linear
        solve for z with the nearest-point parameters t_i.
    """
    pts = check_trajectory(points, start, goal, tol)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    total = seg.sum()
    if total <= 0:
        raise InvalidInputError("trajectory has zero length; all points coincide")
    t = np.concatenate([[0.0], np.cumsum(seg) / total])
    a = (1 - t)[:, None] ** 2 * start + t[:, None] ** 2 * goal
    b = 2 * t * (1 - t)
    z = (b[:, None] * (pts - a)).sum(0) / (b**2).sum()  # chord-length start
    # along the start-goal line a near-straight path barely constrains z_θ; a weak ridge towards the
    # symmetric curve keeps that direction well-posed without bending genuinely asymmetric paths
    u = (goal - start) / np.linalg.norm(goal - start)
    ridge_m = ridge * np.outer(u, u)
    mid = 0.5 * (start + goal)
    for _ in range(n_refine):  # joint Gauss-Newton on (z, t_1..t_T), t eliminated by Schur complement
        tt = t[:, None]
        b = 2 * t * (1 - t)
        r = (1 - tt) ** 2 * start + b[:, None] * z + tt**2 * goal - pts
        d1 = 2 * (1 - tt) * (z - start) + 2 * tt * (goal - z)
        dd = np.maximum((d1 * d1).sum(1), 1e-12)
        proj = np.eye(2)[None] - d1[:, :, None] * d1[:, None, :] / dd[:, None, None]  # normal projector
        lhs = (b[:, None, None] ** 2 * proj).sum(0) + ridge_m * (b**2).sum()
        rhs = -(b[:, None] * np.einsum("nij,nj->ni", proj, r)).sum(0) - ridge_m @ (z - mid) * (b**2).sum()
        dz = np.linalg.solve(lhs, rhs)
        dt = -((d1 * r).sum(1) + b * (d1 @ dz)) / dd
        z = z + dz
        t = np.clip(t + dt, 0.0, 1.0)
        t[0], t[-1] = 0.0, 1.0
        if np.abs(dz).max() < 1e-9:
            break
    return z


def fit_control_points(
    trajectories: Sequence[np.ndarray], start: np.ndarray, goal: np.ndarray, tol: float = 0.02
) -> np.ndarray:
    """``fit_control_point`` for a list of sequences of varying length; returns array, shape (n, 2)."""
    out = np.empty((len(trajectories), 2))
    for i, tr in enumerate(trajectories):
        out[i] = fit_control_point(tr, start, goal, tol)
    return out
