"""Table 10's metric: the minimum distance from a trajectory to each part of the inspection task.

The point is the wrist camera (the env's ``eef_pos``: the camera sits at the grip site) and the distance is 3-D,
to the part's *inspection point*, ``height`` above the part on the table. That is the point the expert aims at
and the env's visit test uses (a part counts as inspected within ``visit_radius`` = 0.04 m of it), so a
trajectory that inspects a part scores below the visit radius and one that passes by scores how far it
missed. Units are metres; the parts lie 0.15-0.45 m apart on the table, so misses span the thesis's range
(0.03-0.3 in Table 10, whose scene has parts a similar fraction of a metre apart). Measuring to the part on the
table instead would add the inspection height (0.14 m) to every value and hide the small differences that
Table 10 compares.
"""

from __future__ import annotations

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.tasks.inspection.env import N_PARTS, InspectionConfig


def min_part_distances(eef: np.ndarray, parts: np.ndarray,
                       height: float = InspectionConfig().inspect_height) -> np.ndarray:
    """array (4,): for each part, the smallest camera-to-inspection-point distance over the trajectory (m).

    Args:
        eef: (T, 3) camera positions (``obs["eef_pos"]`` per step).
        parts: (4, 3) static part positions, or (T, 4, 3) the parts' positions at the same time steps as
            ``eef`` (``obs["parts"]`` per step; moving parts are compared at the same instant).
        height: the inspection point's height above the part (m).
    """
    e = np.asarray(eef, dtype=np.float64)
    p = np.asarray(parts, dtype=np.float64)
    if e.ndim != 2 or e.shape[1] != 3 or e.shape[0] == 0:
        raise InvalidInputError(f"eef must be (T, 3) with T >= 1, got shape {e.shape}")
    if p.shape == (N_PARTS, 3):
        p = np.broadcast_to(p, (e.shape[0], N_PARTS, 3))
    if p.shape != (e.shape[0], N_PARTS, 3):
        raise InvalidInputError(f"parts must be (4, 3) or (T, 4, 3) with T = {e.shape[0]}, got shape {p.shape}")
    points = p + np.array([0.0, 0.0, height])
    return np.linalg.norm(e[:, None, :] - points, axis=-1).min(axis=0)
