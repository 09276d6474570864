"""2-D workbench task of moving a drill to the other robot's work space (Fig 27, §4.8.4).

A 400×300 pixel top-down area with two objects; demonstrations are free-form point sequences (random
smooth curves through random via points, sampled at a random number of points), not Bézier curves.
Simulated participants label them with Eq. 14 and their own true thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from skillweave.specify.rules import distances, is_valid

AREA = (400, 300)  # width, height in pixels
DRILL_START = np.array([30.0, 150.0])
DRILL_GOAL = np.array([370.0, 150.0])
OBJECTS = np.array([[150.0, 115.0], [255.0, 190.0]])


@dataclass(frozen=True)
class Participant:
    """True Eq. 14 parameters of one simulated participant (pixels)."""

    name: str
    t_min: int
    t_object: tuple[int, int]
    f_max: int

    @property
    def radii(self) -> np.ndarray:
        return self.t_min + np.array(self.t_object)

    def truth(self) -> dict[str, int]:
        return {"T_min": self.t_min, **{f"R_{k + 1}": int(r) for k, r in enumerate(self.radii)}}


PARTICIPANTS = (
    Participant("user1", 30, (55, 85), 1500),
    Participant("user2", 22, (70, 45), 2500),
    Participant("user3", 45, (30, 60), 900),
)


def random_paths(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``n`` free-form demonstrations: splines through 1-3 via points, 40-140 points each (x, y pixels)."""
    out = []
    w, h = AREA
    for _ in range(n):
        k = int(rng.integers(1, 4))
        xs = np.sort(rng.uniform(70, w - 70, k))
        via = np.stack([xs, rng.uniform(10, h - 10, k)], -1)
        ctrl = np.vstack([DRILL_START, via, DRILL_GOAL])
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ctrl, axis=0), axis=1))])
        spline = CubicSpline(s / s[-1], ctrl, bc_type="natural")
        m = int(rng.integers(40, 141))
        t = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, m - 2)]))
        pts = spline(t)
        pts[1:-1] += rng.normal(0, 1.0, (m - 2, 2))
        out.append(np.clip(pts, 0, [w - 1, h - 1]))
    return out


def demonstrations(p: Participant, n_valid: int, n_invalid: int, rng: np.random.Generator
                   ) -> tuple[list[np.ndarray], np.ndarray]:
    """Random valid and invalid demonstrations of ``p`` (valid first), labelled by its true rule."""
    got: dict[bool, list[np.ndarray]] = {True: [], False: []}
    for _ in range(50):
        paths = random_paths(400, rng)
        for tr, d in zip(paths, distances(paths, OBJECTS)):
            v = is_valid(d, p.t_min, p.radii, p.f_max)
            if len(got[v]) < (n_valid if v else n_invalid):
                got[v].append(tr)
        if len(got[True]) >= n_valid and len(got[False]) >= n_invalid:
            break
    return got[True] + got[False], np.array([True] * len(got[True]) + [False] * len(got[False]))
