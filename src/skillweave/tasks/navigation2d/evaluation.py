"""What the LfII reproduction measures on the 2-D task: Table 8's region starts, Table 9's region coverage,
which demonstrator stands in for the person, and the per-demonstration record a figure or video needs."""

from __future__ import annotations

from typing import Any

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.envs.navigation2d import NavigationTask
from skillweave.interact.demonstrators import Demonstrator, ExpertDemonstrator, KeyboardDemonstrator, SimulatedKeys
from skillweave.interact.lfii import Demonstration
from skillweave.interact.policy import GPPolicy

DEMONSTRATORS = ("expert", "keyboard")


def make_demonstrator(name: str, task: NavigationTask) -> Demonstrator:
    """``"expert"``: Π with heading noise 0.1 rad, step 0.1; ``"keyboard"``: 8 directions, step 0.1."""
    if name == "expert":
        return ExpertDemonstrator(task.targets, step=0.1, noise=0.1)
    if name == "keyboard":
        return KeyboardDemonstrator(SimulatedKeys(task.targets), step=0.1)
    raise InvalidInputError(f"demonstrator must be one of {DEMONSTRATORS}, got {name!r}")


def evaluate_regions(
    policy: GPPolicy,
    task: NavigationTask,
    n: int,
    horizon: int,
    rng: np.random.Generator,
    y_range: tuple[float, float] | None = None,
) -> list[float]:
    """Table 8: fraction of uniform starts in each region whose rollout reaches that region's target.

    Starts: x uniform between target k−1 (or the start line) and target k, y uniform in ``y_range``
    (default: the start distribution's ±π/2), with k targets already visited.
    """
    y_range = y_range or task.start_y_range
    out = []
    for k in range(task.n_targets):
        lo, hi = task.region_x(k)
        pos = np.column_stack([rng.uniform(lo, hi, n), rng.uniform(*y_range, n)])
        phase = np.full(n, k)
        for _ in range(horizon):
            a = policy.predict(np.column_stack([pos, phase]))
            pos = task.clip(pos + a)
            phase = np.minimum(task.advance(pos, phase), k + 1)
        out.append(float((phase > k).mean()))
    return out


def region_kept(centers: np.ndarray, radii: np.ndarray, keep: np.ndarray, task: NavigationTask) -> list[bool]:
    """Per target: some kept node's ball (centers (n, 2), radii (n,), keep (n,) bool) overlaps its disc."""
    out = []
    for tgt in task.targets:
        d = np.linalg.norm(centers[keep] - tgt, axis=1)
        out.append(bool(np.any(d < radii[keep] + task.radius)))
    return out


def demonstration_record(demo: Demonstration) -> dict[str, Any]:
    """JSON-able record of one demonstration: states (T+1, 3), commands and executed steps (T, 2), pushed (T,),
    Δπ (T,; None where undefined)."""
    return {
        "observations": demo.observations.round(5).tolist(),
        "commands": demo.demo_actions.round(5).tolist(),
        "executed": demo.executed.round(5).tolist(),
        "intervened": demo.intervened.tolist(),
        "alignment": [None if not np.isfinite(a) else round(float(a), 5) for a in demo.alignment],
    }
