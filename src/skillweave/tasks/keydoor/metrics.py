"""Episode metrics of composed KeyDoor runs read from composer traces."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from skillweave.compose.trace import Trace

DISTRACTORS = ("go_to_corner", "drop_key")  # skills that never advance the task


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate (95 % for z = 1.96); (0, 1) when n = 0."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def executed(trace: Trace) -> list[str]:
    """Names of the skills the trace actually ran, in order."""
    return [d.chosen for d in trace.decisions if d.outcome is not None and d.chosen is not None]


def summarise(traces: Sequence[Trace]) -> dict[str, Any]:
    """Success rate with its Wilson 95 % interval, activations and env steps of successful runs, how often
    a distractor or regressive skill ran, and the most common skill sequences."""
    ok = [t.success for t in traces]
    runs = [executed(t) for t in traces]
    steps = [sum(d.outcome.steps for d in t.decisions if d.outcome is not None) for t in traces]
    good = [i for i, s in enumerate(ok) if s]
    seqs = Counter(" > ".join(r) for r in runs)
    return {
        "success_rate": float(np.mean(ok)) if ok else float("nan"),
        "n_seeds": len(ok),
        "wilson95": list(wilson_interval(sum(ok), len(ok))),
        "mean_activations": float(np.mean([len(runs[i]) for i in good])) if good else None,
        "mean_env_steps": float(np.mean([steps[i] for i in good])) if good else None,
        "distractor_activations": int(sum(n in DISTRACTORS for r in runs for n in r)),
        "failed_seeds": [t.seed for t in traces if not t.success],
        "sequences": [{"sequence": s, "count": c} for s, c in seqs.most_common(3)],
    }
