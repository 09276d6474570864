"""A scripted walker's demonstrations of the random walk: it steps right with probability ``right_prob``
(left otherwise, the wall at state 1) until it reaches the goal."""

from __future__ import annotations

import numpy as np

from skillweave.core.episode import Episode

STATE_KEY = "observation.state"


def demonstrations(n_states: int, n: int, right_prob: float, rng: np.random.Generator) -> list[Episode]:
    """``n`` walks from state 1 to the goal ``n_states + 1``; feature ``observation.state`` (T_i, 1)."""
    demos = []
    for i in range(n):
        pos, seq = 1, [1]
        while pos < n_states + 1:
            pos = max(1, pos + (1 if rng.random() < right_prob else -1))
            seq.append(pos)
        demos.append(Episode({STATE_KEY: np.asarray(seq, np.float64)[:, None]}, {"demo": i}))
    return demos
