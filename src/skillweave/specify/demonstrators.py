"""Simulated demonstrators (§4.7.1, Fig 23.1): careful, normal and aggressive user types.

* careful: valid iff the path keeps ``clearance`` from every item;
* normal: valid iff it keeps ``clearance`` from glasses (other items ignored);
* aggressive: valid iff it is nearly the shortest path (length ≤ ``(1 + slack)`` × straight line).

A demonstrator shows valid *and* invalid examples per scene. Like a human showing what they mean, it
avoids borderline examples: candidates whose margin to its own rule is within ``band`` are not shown.
Demonstrations are noisy point sequences of varying length; labels come from the rule applied to the
recorded sequence itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path
from skillweave.specify.scenes import GOAL, START, Scene, symbol_distance

USER_TYPES: tuple[str, ...] = ("careful", "normal", "aggressive")
Z_LOW, Z_HIGH = 0.0, 1.0  # box of control points a demonstrator considers (bends of ≤ 0.3 table widths)


@dataclass(frozen=True)
class DemonstratorConfig:
    """Rule parameters (table units) and how demonstrations are recorded."""

    clearance: float = 0.04
    slack: float = 0.08
    band: float = 0.03  # clearance band (table units) / length-ratio band not shown to the learner
    noise: float = 0.003
    n_points: tuple[int, int] = (25, 60)


def check_user_type(user_type: str, known: tuple[str, ...] = USER_TYPES) -> str:
    if user_type not in known:
        raise InvalidInputError(f"unknown user type {user_type!r}; known types: {', '.join(known)}")
    return user_type


def densify(points: np.ndarray, n: int = 160) -> np.ndarray:
    """Resample a polyline, shape (T, 2), uniformly in arc length to shape (n, 2)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.linspace(0, s[-1], n)
    return np.stack([np.interp(q, s, points[:, 0]), np.interp(q, s, points[:, 1])], axis=-1)


def rule_margin(paths: np.ndarray, scene: Scene, user_type: str, cfg: DemonstratorConfig) -> np.ndarray:
    """Signed margin of each path to ``user_type``'s rule: > 0 valid, < 0 invalid.

    Args:
        paths: array, shape (n, T, 2), densely sampled paths.

    Returns:
        array, shape (n,): clearance − ``clearance`` (table units) for careful/normal,
        ``slack`` − (length / straight − 1) for aggressive.
    """
    check_user_type(user_type)
    if user_type == "aggressive":
        length = np.linalg.norm(np.diff(paths, axis=1), axis=-1).sum(-1)
        return cfg.slack - (length / np.linalg.norm(scene.goal - scene.start) - 1.0)
    syms = [s for s in scene.symbols if user_type == "careful" or s.type == "glass"]
    if not syms:
        return np.full(len(paths), np.inf)
    return symbol_distance(paths, syms).min(axis=(1, 2)) - cfg.clearance


def is_valid(trajectories: list[np.ndarray] | np.ndarray, scene: Scene, user_type: str,
             cfg: DemonstratorConfig | None = None) -> np.ndarray:
    """The demonstrator's own judgement of point sequences (any lengths); returns bool array, shape (n,)."""
    cfg = cfg or DemonstratorConfig()
    paths = np.stack([densify(np.asarray(t, float)) for t in trajectories])
    return rule_margin(paths, scene, user_type, cfg) > 0


def z_valid(z: np.ndarray, scene: Scene, user_type: str, cfg: DemonstratorConfig | None = None) -> np.ndarray:
    """Rule applied to the executable Bézier paths of control points ``z``, shape (n, 2); bool (n,)."""
    cfg = cfg or DemonstratorConfig()
    return rule_margin(bezier_path(np.atleast_2d(z), scene.start, scene.goal, 120), scene, user_type, cfg) > 0


def record(z: np.ndarray, rng: np.random.Generator, cfg: DemonstratorConfig) -> list[np.ndarray]:
    """Noisy point sequences of random length along the Bézier curves of ``z``, shape (n, 2)."""
    out = []
    for zi in z:
        n = int(rng.integers(cfg.n_points[0], cfg.n_points[1] + 1))
        t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, n - 2)]))
        pts = ((1 - t) ** 2)[:, None] * START + (2 * t * (1 - t))[:, None] * zi + (t**2)[:, None] * GOAL
        pts[1:-1] += rng.normal(0, cfg.noise, (n - 2, 2))
        out.append(pts)
    return out


def demonstrate(scene: Scene, user_type: str, n: int, rng: np.random.Generator,
                cfg: DemonstratorConfig | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """``n`` demonstrations (half valid, half invalid, shuffled) of ``user_type`` in ``scene``.

    Returns:
        (trajectories, valid): list of arrays, shape (T_i, 2), and bool array, shape (n,).
        Returns fewer examples of a class the scene cannot produce.
    """
    cfg = cfg or DemonstratorConfig()
    n_valid = (n + 1) // 2
    want = {True: n_valid, False: n - n_valid}
    got: dict[bool, list[np.ndarray]] = {True: [], False: []}
    band = cfg.band
    for _ in range(20):
        z = rng.uniform(Z_LOW, Z_HIGH, size=(256, 2))
        trs = record(z, rng, cfg)
        paths = np.stack([densify(t) for t in trs])
        m = rule_margin(paths, scene, user_type, cfg)
        for tr, mi in zip(trs, m):
            if abs(mi) < band:
                continue
            key = bool(mi > 0)
            if len(got[key]) < want[key]:
                got[key].append(tr)
        if all(len(got[k]) >= want[k] for k in want):
            break
    trs = got[True] + got[False]
    valid = np.array([True] * len(got[True]) + [False] * len(got[False]))
    order = rng.permutation(len(trs))
    return [trs[i] for i in order], valid[order]
