"""Watch a composition (ch. 3): load a saved composer trace, validated, as the page's step-by-step view."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from skillweave.compose.trace import Trace
from skillweave.core.validation import InvalidInputError

from .protocol import MAX_TRACE_BODY, TraceModel, parse


def load_trace_text(text: str | bytes) -> Trace:
    """Schema-check (sizes, types, skill names) then build the library's :class:`Trace`."""
    model = parse(text, TraceModel, MAX_TRACE_BODY)
    return Trace.from_dict(model.model_dump())


def find_traces(root: Path, limit: int = 200) -> dict[str, Path]:
    """Trace files under ``root`` (``*trace*.json``), by path relative to it: the only names the page may open."""
    if not root.is_dir():
        return {}
    found = sorted(p for p in root.rglob("*trace*.json") if p.is_file() and p.stat().st_size <= MAX_TRACE_BODY)
    return {str(p.relative_to(root)): p for p in found[:limit]}


def trace_view(trace: Trace, name: str) -> dict[str, Any]:
    """What the page draws: per decision the state, each skill's score and predicted state, chosen, outcome."""
    if not trace.decisions:
        raise InvalidInputError("the trace has no decisions to show")
    states = [v for d in trace.decisions for v in d.state[:1]]
    states += [d.outcome.state_after[0] for d in trace.decisions if d.outcome is not None and d.outcome.state_after]
    states += [p[0] for d in trace.decisions for p in d.predicted.values() if p]
    return {
        "name": name,
        "skills": trace.skills,
        "success": trace.success,
        "stop_reason": trace.stop_reason,
        "faults": trace.faults,
        "sequence": trace.sequence,
        "n_activations": trace.n_activations,
        "state_range": [min(states), max(states)] if states else [0.0, 1.0],
        "decisions": [
            {
                "index": d.index,
                "state": d.state,
                "applicable": d.applicable,
                "scores": d.scores,
                "predicted": d.predicted,
                "chosen": d.chosen,
                "errors": d.errors,
                "outcome": None if d.outcome is None else {
                    "status": d.outcome.status, "steps": d.outcome.steps, "state_after": d.outcome.state_after,
                    "message": d.outcome.message},
                "faults": [f for f in trace.faults if f.get("decision") == d.index],
            }
            for d in trace.decisions
        ],
    }
