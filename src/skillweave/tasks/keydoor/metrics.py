"""Episode metrics of composed KeyDoor runs read from composer traces, and a drawing of one episode."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.compose.trace import Trace
from skillweave.core.results import wilson_interval
from skillweave.tasks.keydoor.env import Cell, KeyDoorEnv
from skillweave.tasks.keydoor.library import SKILL_NAMES

DISTRACTORS = ("go_to_corner", "drop_key")  # skills that never advance the task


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


def draw_episode(ax: Any, trace: Trace, cells: Sequence[Cell], title: str = "composed") -> None:
    """Draw a composed episode on its layout: the agent's path (``cells``, one per reset and step, e.g. the
    ``cell_of`` the observations an ``envs.recording.FrameRecorder`` kept) coloured by the skill that walked it."""
    import matplotlib.pyplot as plt

    env = KeyDoorEnv()
    env.reset(seed=trace.seed)
    ax.imshow(env.render(), origin="upper")
    colours = plt.get_cmap("tab10")
    ran = [d for d in trace.decisions if d.outcome is not None and d.chosen is not None]
    k = 0
    for i, d in enumerate(ran):
        assert d.outcome is not None and d.chosen is not None
        seg = np.array(cells[k : k + d.outcome.steps + 1], float)
        k += d.outcome.steps
        seg += 0.3 * (i / max(len(ran) - 1, 1) - 0.5)  # offset each activation: a path walked back stays visible
        ax.plot(seg[:, 0], seg[:, 1], "-o", ms=3, color=colours(SKILL_NAMES.index(d.chosen)),
                label=f"{i + 1}. {d.chosen} ({d.outcome.steps} steps)")
    ax.text(*cells[0], "S", ha="center", va="center", color="white", fontsize=8, weight="bold")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(f"{title}, layout seed {trace.seed}: {'success' if trace.success else 'failure'}", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def draw_model_table(ax: Any, table: dict[str, dict[str, Any]]) -> None:
    """Bars of composed success and decision agreement per model family (``table[name]`` holds
    ``success_rate``, ``decision_agreement``, ``mean_activations`` and ``n_seeds``)."""
    names = list(table)
    x = np.arange(len(names))
    sr = [table[n]["success_rate"] for n in names]
    da = [table[n]["decision_agreement"] or 0.0 for n in names]
    ax.bar(x - 0.2, sr, 0.4, label="composed success")
    ax.bar(x + 0.2, da, 0.4, label="decision agreement")
    for i in range(len(names)):
        ax.text(i - 0.2, sr[i] + 0.01, f"{sr[i]:.2f}", ha="center", fontsize=7)
        ax.text(i + 0.2, da[i] + 0.01, f"{da[i]:.2f}", ha="center", fontsize=7)
    ax.set_xticks(x, [f"{n}\n{table[n]['mean_activations'] or 0:.1f} activations" for n in names], fontsize=8)
    ax.set_ylim(0, 1.1)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"same activations, {table[names[0]]['n_seeds']} held-out layouts", fontsize=9)


def plot(trace: Any, cells: list[tuple[int, int]], table: dict[str, Any], path: Path, headline: str) -> Path:
    """Left: the composed episode on the grid (path coloured by skill); right: the model-family table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1.1, 1]})
    draw_episode(a, trace, cells, f"composed ({headline} models)")
    draw_model_table(b, table)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
