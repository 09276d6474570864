"""Decision traces of the composer: what each skill was predicted to do, what was chosen, what happened."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.validation import InvalidInputError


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
    def from_dict(cls, d: Any, where: str = "trace") -> Trace:
        """Rebuild a trace from :meth:`to_dict` output, checking every field's type.

        A wrongly shaped document is an :class:`InvalidInputError` naming ``where`` and the field path
        (e.g. ``decisions[3].outcome.steps``), never a ``KeyError`` or ``TypeError`` from inside.
        """
        _expect(d, dict, where, "the document")
        for key in ("skills", "decisions", "success"):
            if key not in d:
                raise InvalidInputError(f"{where}: missing field {key!r} (not a trace written by Trace.to_json?)")
        skill_list = _expect(d["skills"], list, where, "skills")
        skills = [_expect(n, str, where, f"skills[{i}]") for i, n in enumerate(skill_list)]
        records = _expect(d["decisions"], list, where, "decisions")
        decisions = [_decision(r, where, f"decisions[{i}]") for i, r in enumerate(records)]
        faults = _expect(d.get("faults", []), list, where, "faults")
        for i, f in enumerate(faults):
            _expect(f, dict, where, f"faults[{i}]")
        seed = d.get("seed")
        if seed is not None:
            _expect(seed, int, where, "seed")
        return cls(
            skills=skills,
            decisions=decisions,
            success=_expect(d["success"], bool, where, "success"),
            stop_reason=_expect(d.get("stop_reason", ""), str, where, "stop_reason"),
            faults=list(faults),
            seed=seed,
        )

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        """Read a trace JSON; unreadable, invalid or wrongly shaped files raise InvalidInputError naming it."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise InvalidInputError(f"{path} is not valid JSON: {e}") from e
        except OSError as e:
            raise InvalidInputError(f"cannot read trace {path}: {e.strerror or e}") from e
        return cls.from_dict(doc, where=str(path))


_JSON_TYPE = {dict: "an object", list: "a list", str: "a string", int: "an integer", bool: "true/false",
              float: "a number"}


def _expect(value: Any, kind: type, where: str, field_path: str) -> Any:
    # bool is an int subclass and int is accepted where a float is expected (JSON has one number type).
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise InvalidInputError(
            f"{where}: field {field_path} must be {_JSON_TYPE[kind]}, got {type(value).__name__} {value!r:.60}"
        )
    return float(value) if kind is float else value


def _floats(value: Any, where: str, field_path: str) -> list[float]:
    items = _expect(value, list, where, field_path)
    return [_expect(x, float, where, f"{field_path}[{i}]") for i, x in enumerate(items)]


def _decision(r: Any, where: str, at: str) -> DecisionRecord:
    _expect(r, dict, where, at)
    fields = ("index", "state", "applicable", "scores", "predicted", "predicted_std", "chosen")
    for key in fields:
        if key not in r:
            raise InvalidInputError(f"{where}: missing field {at}.{key}")
    unknown = sorted(set(r) - {*fields, "errors", "outcome", "greedy_scores", "predicted_failure", "decide_ms"})
    if unknown:
        raise InvalidInputError(f"{where}: unknown field(s) {unknown} in {at}")
    chosen = r["chosen"]
    if chosen is not None:
        _expect(chosen, str, where, f"{at}.chosen")
    scores = {
        _expect(k, str, where, f"{at}.scores"): (None if v is None else _expect(v, float, where, f"{at}.scores.{k}"))
        for k, v in _expect(r["scores"], dict, where, f"{at}.scores").items()
    }
    out = r.get("outcome")
    return DecisionRecord(
        index=_expect(r["index"], int, where, f"{at}.index"),
        state=_floats(r["state"], where, f"{at}.state"),
        applicable={k: _expect(v, bool, where, f"{at}.applicable.{k}")
                    for k, v in _expect(r["applicable"], dict, where, f"{at}.applicable").items()},
        scores=scores,
        predicted={k: _floats(v, where, f"{at}.predicted.{k}")
                   for k, v in _expect(r["predicted"], dict, where, f"{at}.predicted").items()},
        predicted_std={k: _floats(v, where, f"{at}.predicted_std.{k}")
                       for k, v in _expect(r["predicted_std"], dict, where, f"{at}.predicted_std").items()},
        chosen=chosen,
        errors={k: _expect(v, str, where, f"{at}.errors.{k}")
                for k, v in _expect(r.get("errors", {}), dict, where, f"{at}.errors").items()},
        outcome=None if out is None else _outcome(out, where, f"{at}.outcome"),
        greedy_scores={
            _expect(k, str, where, f"{at}.greedy_scores"): (
                None if v is None else _expect(v, float, where, f"{at}.greedy_scores.{k}"))
            for k, v in _expect(r.get("greedy_scores", {}), dict, where, f"{at}.greedy_scores").items()},
        predicted_failure={k: _expect(v, float, where, f"{at}.predicted_failure.{k}")
                           for k, v in _expect(r.get("predicted_failure", {}), dict, where,
                                               f"{at}.predicted_failure").items()},
        decide_ms=_expect(r.get("decide_ms", 0.0), float, where, f"{at}.decide_ms"),
    )


def _outcome(o: Any, where: str, at: str) -> Outcome:
    _expect(o, dict, where, at)
    for key in ("status", "steps", "state_after"):
        if key not in o:
            raise InvalidInputError(f"{where}: missing field {at}.{key}")
    unknown = sorted(set(o) - {"status", "steps", "state_after", "reward", "message", "score_after"})
    if unknown:
        raise InvalidInputError(f"{where}: unknown field(s) {unknown} in {at}")
    score_after = o.get("score_after")
    return Outcome(
        status=_expect(o["status"], str, where, f"{at}.status"),
        steps=_expect(o["steps"], int, where, f"{at}.steps"),
        state_after=_floats(o["state_after"], where, f"{at}.state_after"),
        reward=_expect(o.get("reward", 0.0), float, where, f"{at}.reward"),
        message=_expect(o.get("message", ""), str, where, f"{at}.message"),
        score_after=None if score_after is None else _expect(score_after, float, where, f"{at}.score_after"),
    )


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
