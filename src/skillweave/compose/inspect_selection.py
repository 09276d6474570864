"""``skillweave inspect selection NAME.json``: the selection diagnostic of a composition reproduction.

Reads the ``selection`` block that ``compose.diagnostics.selection_report`` results are stored under
(decision agreement with the choice under true futures, per-skill failure calibration and end-state error
against copy-last) and prints it as a table; ``--trace`` adds, per decision of a saved trace, the lookahead
value beside the greedy (Eq. 10) score, the predicted failure probability and the decision time.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console
from rich.table import Table

from skillweave.core.validation import InvalidInputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("results", type=Path, help="a reproduction's NAME.json with a 'selection' block")
    p.add_argument("--trace", type=Path, default=None, help="also show the decisions of this trace JSON")


def _fmt(x: object) -> str:
    return "–" if x is None else (f"{x:.3f}" if isinstance(x, float) else str(x))


def main(args: argparse.Namespace) -> int:
    try:
        doc = json.loads(args.results.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise InvalidInputError(f"{args.results}: not a readable results JSON ({e})") from e
    sel = doc.get("selection") if isinstance(doc, dict) else None
    if not isinstance(sel, dict) or "decision_agreement" not in sel:
        raise InvalidInputError(f"{args.results}: no 'selection' block with 'decision_agreement'")
    con = Console()
    con.print(f"decision agreement {_fmt(sel['decision_agreement'])} over {sel.get('decisions')} decisions")
    t = Table("skill", "probes", "predicted failure", "observed failure", "end error", "copy-last error")
    for name, c in sorted(sel.get("per_skill", {}).items()):
        t.add_row(name, *(_fmt(c.get(k)) for k in ("probes", "predicted_failure", "observed_failure", "end_error",
                                                     "copy_last_error")))
    con.print(t)
    if args.trace is not None:
        from skillweave.compose.trace import Trace

        tr = Trace.load(args.trace)
        d = Table("decision", "chosen", "skill", "value", "greedy E[G]", "P(failure)", "ms")
        for rec in tr.decisions:
            for n, v in rec.scores.items():
                if v is None:
                    continue
                d.add_row(str(rec.index), "*" if n == rec.chosen else "", n, _fmt(v),
                          _fmt(rec.greedy_scores.get(n, v)), _fmt(rec.predicted_failure.get(n)), _fmt(rec.decide_ms))
        con.print(d)
    return 0
