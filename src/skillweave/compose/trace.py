"""Decision traces of the composer: what each skill was predicted to do, what was chosen, what happened."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Outcome:
    """What actually happened when the chosen skill ran."""

    status: str
    steps: int
    state_after: list[float]
    reward: float = 0.0
    message: str = ""
    score_after: float | None = None


@dataclass
class DecisionRecord:
    """One decision of π_Ω (Eq. 10).

    ``predicted[name]`` is the mean of skill ``name``'s n-step predicted planning state over its samples,
    ``predicted_std[name]`` its per-dimension spread; ``scores[name]`` is E[G(D^n(s))] (``None`` where the
    skill was not applicable or its prediction failed; the reason is in ``errors``).
    """

    index: int
    state: list[float]
    applicable: dict[str, bool]
    scores: dict[str, float | None]
    predicted: dict[str, list[float]]
    predicted_std: dict[str, list[float]]
    chosen: str | None
    errors: dict[str, str] = field(default_factory=dict)
    outcome: Outcome | None = None
    greedy_scores: dict[str, float | None] = field(default_factory=dict)  # E[G(end)] beside a lookahead's values
    predicted_failure: dict[str, float] = field(default_factory=dict)  # outcome models' P(failure)
    decide_ms: float = 0.0


@dataclass
class Trace:
    """Every decision of one composed episode."""

    skills: list[str]
    decisions: list[DecisionRecord] = field(default_factory=list)
    success: bool = False
    stop_reason: str = ""
    faults: list[dict[str, Any]] = field(default_factory=list)
    seed: int | None = None

    @property
    def n_activations(self) -> int:
        """Number of skill activations that were executed."""
        return sum(d.outcome is not None for d in self.decisions)

    @property
    def total_steps(self) -> int:
        return sum(d.outcome.steps for d in self.decisions if d.outcome is not None)

    @property
    def sequence(self) -> list[str]:
        """Names of the executed skills, in order."""
        return [d.chosen for d in self.decisions if d.outcome is not None and d.chosen is not None]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["n_activations"] = self.n_activations
        d["sequence"] = self.sequence
        return d

    def to_json(self, path: str | Path | None = None) -> str:
        """Serialise (and optionally write) the trace as JSON."""
        text = json.dumps(self.to_dict(), indent=1, default=_json_default)
        if path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(text)
        return text

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Trace:
        decisions = []
        for r in d["decisions"]:
            r = dict(r)
            out = r.pop("outcome")
            decisions.append(DecisionRecord(**r, outcome=Outcome(**out) if out else None))
        return cls(
            skills=list(d["skills"]),
            decisions=decisions,
            success=bool(d["success"]),
            stop_reason=d.get("stop_reason", ""),
            faults=list(d.get("faults", [])),
            seed=d.get("seed"),
        )

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        return cls.from_dict(json.loads(Path(path).read_text()))


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


def plot_trace(
    trace: Trace, path: str | Path, dim: int = 0, title: str | None = None, value: str = "state"
) -> Path:
    """Fig 16-style plot: per planning step, each skill's prediction (bars) and the chosen one (outlined).

    Args:
        trace: a composed episode.
        path: PNG to write.
        dim: which planning-state dimension to draw when ``value="state"``.
        value: ``"state"`` draws predicted state[dim] against the actual state (red); ``"score"`` draws
            each skill's expected goal score E[G(D^n(s))], which reads better for latent states.
    """
    if value not in ("state", "score"):
        raise ValueError(f"value must be 'state' or 'score', got {value!r}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    decisions = [d for d in trace.decisions if d.outcome is not None]
    n = len(decisions)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * n + 2), 4.2))
    colors = plt.get_cmap("tab10")
    k = len(trace.skills)
    width = 0.8 / max(k, 1)
    labelled: set[str] = set()
    for i, dec in enumerate(decisions):
        for j, name in enumerate(trace.skills):
            if value == "state":
                y = dec.predicted[name][dim] if name in dec.predicted else None
            else:
                y = dec.scores.get(name)
            if y is None:
                continue
            x = i + (j - (k - 1) / 2) * width
            chosen = name == dec.chosen
            ax.bar(x, y, width=width * 0.9, color=colors(j % 10), alpha=1.0 if chosen else 0.45,
                   edgecolor="black" if chosen else "none", linewidth=1.2,
                   label=name if name not in labelled else None)
            labelled.add(name)
    if n and value == "state":
        xs = np.arange(n + 1) - 0.5
        actual = [decisions[0].state[dim]] + [d.outcome.state_after[dim] for d in decisions]
        ax.step(xs, actual, where="post", color="red", linewidth=2.0, label="actual state")
    ax.set_xticks(range(n))
    ax.set_xticklabels([f"{i}\n{d.chosen}" for i, d in enumerate(decisions)], fontsize=7)
    ax.set_xlabel("planning step (chosen skill)")
    ax.set_ylabel(f"predicted state[{dim}]" if value == "state" else "expected goal score E[G(D^n(s))]")
    ax.set_title(title or f"composer trace: {'success' if trace.success else 'failure'} "
                 f"in {trace.n_activations} activations")
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.25 * (hi - lo))  # headroom so the legend does not hide the bars
    ax.legend(fontsize=7, ncol=3, loc="upper left", framealpha=0.8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
