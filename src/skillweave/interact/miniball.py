"""Minimum enclosing balls: exact Welzl for low dimensions, a Frank–Wolfe core-set method for high ones.

Welzl's algorithm (used by the thesis, §5.3.1) is exact but its expected cost grows like (d+1)! in the
dimension, which is why ``miniball``/``cyminiball`` stall on full-rank 512-d data. The high-d method solves
the dual QP  min_λ λᵀGλ − Σ λ_i‖p_i‖²  over the simplex (G = PPᵀ) with Yildirim's Frank–Wolfe + away steps
(linear convergence, O(n) per iteration given G), then *polishes*: the points with λ_i > 0 are the support
set, whose circumcentre in their affine hull is the exact centre when all barycentric weights are
non-negative and every point is inside. Polishing makes the result exact to rounding in practice; when it
cannot be certified the Frank–Wolfe ball (radius within ``tol`` relative) is returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillweave.core.validation import InvalidInputError, check_finite


@dataclass(frozen=True)
class Ball:
    """A closed ball.

    Args:
        center: array shape (d,).
        radius: non-negative.
        exact: True when the ball was certified minimal (Welzl, or a verified polish).
    """

    center: np.ndarray
    radius: float
    exact: bool = True

    def contains(self, points: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
        """Membership of points (n, d) -> (n,) bool, with a relative tolerance for rounding."""
        d = np.linalg.norm(np.atleast_2d(points) - self.center, axis=1)
        return d <= self.radius * (1 + rtol) + 1e-12


def _check_points(points: np.ndarray) -> np.ndarray:
    p = check_finite(points, "points")
    if p.ndim != 2 or p.shape[0] == 0:
        raise InvalidInputError(f"points must have shape (n >= 1, d), got {p.shape}")
    return p


def _circumball(support: np.ndarray) -> tuple[np.ndarray, float]:
    """Smallest ball with every point of ``support`` (k, d) on its boundary (centre in their affine hull)."""
    p0 = support[0]
    if support.shape[0] == 1:
        return p0.copy(), 0.0
    a = support[1:] - p0
    gram = a @ a.T
    rhs = 0.5 * np.diag(gram)
    mu, *_ = np.linalg.lstsq(gram, rhs, rcond=None)
    c = p0 + mu @ a
    return c, float(np.max(np.linalg.norm(support - c, axis=1)))


def welzl(points: np.ndarray, rng: np.random.Generator | None = None) -> Ball:
    """Exact minimum enclosing ball (Welzl 1991, iterative form with recursion only on the boundary set).

    Args:
        points: array shape (n, d); meant for small d (cost grows factorially with d).
        rng: shuffles the points (the expected-linear-time guarantee needs a random order).
    """
    p = _check_points(points)
    rng = rng or np.random.default_rng(0)
    p = p[rng.permutation(p.shape[0])]
    d = p.shape[1]
    eps = 1e-10 * (1.0 + float(np.max(np.abs(p))))

    def solve(n: int, boundary: list[int]) -> tuple[np.ndarray, float]:
        if boundary:
            c, r = _circumball(p[boundary])
        else:
            c, r = p[0].copy(), 0.0
        if len(boundary) == d + 1:
            return c, r
        for i in range(n):
            if np.linalg.norm(p[i] - c) > r + eps:
                c, r = solve(i, [*boundary, i])
        return c, r

    c, r = solve(p.shape[0], [])
    return Ball(c, r, exact=True)


def frank_wolfe_ball(points: np.ndarray, tol: float = 1e-10, max_iter: int = 200_000, polish: bool = True) -> Ball:
    """Minimum enclosing ball for any dimension (Frank–Wolfe with away steps on the dual, then polish).

    Args:
        points: array shape (n, d).
        tol: stop when every point is within (1 + tol)·r² and every support point beyond (1 − tol)·r².
        max_iter: iteration cap.
        polish: try to certify the exact ball from the identified support set.
    """
    p = _check_points(points)
    n = p.shape[0]
    if n == 1:
        return Ball(p[0].copy(), 0.0, exact=True)
    # Centre the data: better conditioning of the Gram matrix, and the answer is translation-equivariant.
    shift = p.mean(axis=0)
    q = p - shift
    g = q @ q.T
    sq = np.diag(g).copy()
    # Initialise on two mutually far points (Yildirim 2008).
    a = int(np.argmax(sq))
    b = int(np.argmax(sq - 2 * g[a] + sq[a]))
    lam = np.zeros(n)
    lam[a] += 0.5
    lam[b] += 0.5
    gl = g @ lam
    quad = float(lam @ gl)
    for _ in range(max_iter):
        dist2 = sq - 2 * gl + quad
        r2 = max(float(lam @ dist2), 1e-300)
        j = int(np.argmax(dist2))
        eps_plus = dist2[j] / r2 - 1.0
        supp = lam > 0
        k = int(np.flatnonzero(supp)[np.argmin(dist2[supp])])
        eps_minus = 1.0 - dist2[k] / r2
        if max(eps_plus, eps_minus) <= tol:
            break
        if eps_plus >= eps_minus:
            tau = eps_plus / (2.0 * (1.0 + eps_plus))
            quad = (1 - tau) ** 2 * quad + 2 * tau * (1 - tau) * gl[j] + tau**2 * g[j, j]
            lam *= 1 - tau
            lam[j] += tau
            gl = (1 - tau) * gl + tau * g[j]
        else:
            tau = min(eps_minus / (2.0 * (1.0 - eps_minus)), lam[k] / (1.0 - lam[k]))
            quad = (1 + tau) ** 2 * quad - 2 * tau * (1 + tau) * gl[k] + tau**2 * g[k, k]
            lam *= 1 + tau
            lam[k] -= tau
            lam[k] = max(lam[k], 0.0)
            gl = (1 + tau) * gl - tau * g[k]
    center = lam @ q
    radius = float(np.max(np.linalg.norm(q - center, axis=1)))  # enclose every point, whatever happened
    ball = Ball(center + shift, radius, exact=False)
    if polish:
        exact = _polish(q, lam, radius)
        if exact is not None:
            return Ball(exact.center + shift, exact.radius, exact=True)
    return ball


def _polish(q: np.ndarray, lam: np.ndarray, fw_radius: float) -> Ball | None:
    """Exact ball from the Frank–Wolfe support set, or None when it cannot be certified."""
    supp = np.flatnonzero(lam > 1e-12 * lam.max())
    for _ in range(10):
        s = q[supp]
        p0 = s[0]
        a = s[1:] - p0
        if a.shape[0] == 0:
            return None
        gram = a @ a.T
        mu, *_ = np.linalg.lstsq(gram, 0.5 * np.diag(gram), rcond=None)
        weights = np.concatenate([[1.0 - mu.sum()], mu])
        c = p0 + mu @ a
        r = float(np.max(np.linalg.norm(s - c, axis=1)))
        if weights.min() < -1e-9:
            supp = supp[weights > 1e-12]  # a point wrongly thought to be on the boundary
            continue
        d = np.linalg.norm(q - c, axis=1)
        outside = d > r * (1 + 1e-9) + 1e-12
        if not outside.any():
            # Minimal: centre is a convex combination of boundary points (KKT), and it never exceeds FW.
            return Ball(c, max(r, float(d.max())), exact=True) if r <= fw_radius * (1 + 1e-8) else None
        supp = np.union1d(supp, np.flatnonzero(outside))
    return None


def minimum_enclosing_ball(points: np.ndarray, method: str = "auto", tol: float = 1e-10) -> Ball:
    """Minimum enclosing ball of points (n, d).

    Args:
        method: ``"welzl"`` (exact, low d), ``"frank_wolfe"`` (any d), or ``"auto"``: Welzl for d ≤ 3,
            else Frank–Wolfe + polish.
        tol: Frank–Wolfe tolerance.
    """
    p = _check_points(points)
    if method == "auto":
        method = "welzl" if p.shape[1] <= 3 else "frank_wolfe"
    if method == "welzl":
        return welzl(p)
    if method == "frank_wolfe":
        return frank_wolfe_ball(p, tol=tol)
    raise InvalidInputError(f"unknown method {method!r}; use 'auto', 'welzl' or 'frank_wolfe'")
