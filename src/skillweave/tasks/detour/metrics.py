"""Per-episode measures of a composed run (any :class:`~skillweave.compose.Trace` and goal scorer; used on the
detour and on KeyDoor)."""

from __future__ import annotations

from typing import Any

import numpy as np


def progress_per_activation(trace: Any, scorer: Any) -> np.ndarray:
    """G(after) − G(before) of every executed activation of a :class:`~skillweave.compose.Trace`."""
    pairs = [(d.state, d.outcome.state_after) for d in trace.decisions if d.outcome is not None]
    if not pairs:
        return np.zeros(0)
    g = np.asarray(scorer.score(np.array([p for pair in pairs for p in pair], np.float64)), np.float64)
    return g[1::2] - g[0::2]


def wasted_activations(trace: Any, scorer: Any, tolerance: float = 1e-3) -> int:
    """Activations that did not raise the goal score by more than ``tolerance`` (the final, goal-reaching one
    always counts as progress)."""
    rise = progress_per_activation(trace, scorer)
    if trace.success and len(rise):
        rise[-1] = np.inf
    return int((rise <= tolerance).sum())


def repeated_stalls(trace: Any, scorer: Any, tolerance: float = 1e-3) -> int:
    """Activations that re-select the skill whose previous activation in the episode was wasted (did not raise
    the goal score by more than ``tolerance``): the repetition that progress-aware selection is meant to stop."""
    ran = [d.chosen for d in trace.decisions if d.outcome is not None]
    rise = progress_per_activation(trace, scorer)
    stalled: set[str] = set()
    n = 0
    for name, r in zip(ran, rise):
        n += name in stalled
        if r <= tolerance:
            stalled.add(name)
        else:
            stalled.discard(name)
    return n
