"""``skillweave inspect trace TRACE.json``: plot a saved composer trace (Fig 16 style)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from skillweave.compose.trace import Trace, plot_trace
from skillweave.core.validation import InvalidInputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("trace", type=Path, help="a trace JSON written by Trace.to_json")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: beside the trace)")
    p.add_argument("--dim", type=int, default=0, help="planning-state dimension to draw")
    p.add_argument("--value", choices=["state", "score"], default="state",
                   help="draw predicted states or expected goal scores")


def main(args: argparse.Namespace) -> int:
    if not args.trace.is_file():
        print(f"no trace file at {args.trace}; composer traces are written by Trace.to_json(path)", file=sys.stderr)
        return 2
    try:
        trace = Trace.load(args.trace)
        if args.value == "state":
            _check_dim(trace, args.dim, args.trace)
    except InvalidInputError as e:
        print(f"error: {e}", file=sys.stderr)  # one line, no traceback: the message names file and field
        return 2
    out = args.out or args.trace.with_suffix(".png")
    plot_trace(trace, out, dim=args.dim, value=args.value)
    print(f"{trace.n_activations} activations, success={trace.success}, sequence={trace.sequence}")
    print(f"wrote {out}")
    return 0


def _check_dim(trace: Trace, dim: int, path: Path) -> None:
    sizes = {len(d.state) for d in trace.decisions if d.outcome is not None}
    sizes |= {len(d.outcome.state_after) for d in trace.decisions if d.outcome is not None}
    sizes |= {len(v) for d in trace.decisions if d.outcome is not None for v in d.predicted.values()}
    if sizes and not 0 <= dim < min(sizes):
        raise InvalidInputError(f"{path}: --dim {dim} is outside the planning state (size {min(sizes)})")
