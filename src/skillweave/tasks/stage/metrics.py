"""Measurements on the StageTask: composed success over evaluation episodes, the chosen skill sequences,
and the latent dynamics' n-step error beside copying the last state."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.results import rate_with_interval
from skillweave.dynamics import MLPDynamics
from skillweave.dynamics.inspect import dynamics_error


def success_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate (95% Wilson interval) and mean activations of the successful episodes of ``rows``
    (dicts with ``success`` and ``activations``); every model behind them is fitted on one data seed."""
    ok = [r["success"] for r in rows]
    acts = [r["activations"] for r in rows if r["success"]]
    return {
        **rate_with_interval(int(np.sum(ok)), len(ok)),
        "n_seeds": len(ok),
        "n_training_seeds": 1,  # one data seed trains every model
        "mean_activations": float(np.mean(acts)) if acts else None,
    }


def top_sequences(rows: list[dict[str, Any]], k: int = 3) -> list[dict[str, Any]]:
    """The ``k`` most frequent chosen skill sequences (``row["chosen"]``) with their counts."""
    counts: dict[str, int] = {}
    for r in rows:
        key = " > ".join(r["chosen"])
        counts[key] = counts.get(key, 0) + 1
    return [{"sequence": s, "count": c} for s, c in sorted(counts.items(), key=lambda x: -x[1])[:k]]


def dynamics_metrics(models: Path, held_latents: dict[str, list[np.ndarray]], stride: int,
                     n_steps: int) -> dict[str, Any]:
    """n-step error of each skill's dynamics (``models/dynamics/<name>``) on its held-out latent rollouts,
    its mean over the skills and the copy-last baseline's."""
    per, learned, copy = {}, [], []
    for name, z in held_latents.items():
        e = dynamics_error(MLPDynamics.load(models / "dynamics" / name), z, stride, n_steps, seed=1)
        per[name] = e
        learned.append(e["learned"])
        copy.append(e["copy_last"])
    return {
        "nstep_error": float(np.mean(learned)),
        "copy_last_error": float(np.mean(copy)),
        "n_steps": n_steps,
        "stride_env_steps": stride,
        "per_skill": per,
    }
