"""n-step prediction error of a dynamics model against the copy-last-state baseline."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from skillweave.core.interfaces import Dynamics


def nstep_errors(
    dynamics: Dynamics, sequences: Sequence[np.ndarray], n_steps: int, n_samples: int, rng: np.random.Generator
) -> dict[str, float]:
    """Mean Euclidean error of the n-step prediction (sample mean) vs. the real state n steps later.

    Args:
        sequences: latent trajectories of one skill, each (T_i, d); starts are every t with t + n < T_i.

    Returns:
        ``{"learned": e, "copy_last": e0, "n_starts": N}`` where copy-last predicts s_{t+n} = s_t.
    """
    starts, targets = [], []
    for seq in sequences:
        seq = np.asarray(seq, dtype=np.float64)
        for t in range(len(seq) - n_steps):
            starts.append(seq[t])
            targets.append(seq[t + n_steps])
    if not starts:
        return {"learned": float("nan"), "copy_last": float("nan"), "n_starts": 0}
    s, y = np.stack(starts), np.stack(targets)
    pred = np.asarray(dynamics.sample(s, n_steps, n_samples, rng))[:, :, -1].mean(axis=1)
    return {
        "learned": float(np.linalg.norm(pred - y, axis=1).mean()),
        "copy_last": float(np.linalg.norm(s - y, axis=1).mean()),
        "n_starts": len(s),
    }
