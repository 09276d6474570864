"""``skillweave inspect trace TRACE.json [--video OUT.mp4]``: plot a saved composer trace (Fig 16 style), and
optionally render it as a video: one shot per decision, each applicable skill's value as a bar (the greedy
Eq. 10 score beside it where a lookahead decided), the chosen skill marked, and what happened when it ran."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from skillweave.compose.trace import Trace, plot_trace
from skillweave.core.validation import InvalidInputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("trace", type=Path, help="a trace JSON written by Trace.to_json")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: beside the trace)")
    p.add_argument("--dim", type=int, default=0, help="planning-state dimension to draw")
    p.add_argument("--value", choices=["state", "score"], default="state",
                   help="draw predicted states or expected goal scores")
    p.add_argument("--video", type=Path, default=None, help="also write the decisions as an MP4")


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
    if args.video is not None:
        from skillweave.data.video import write_video

        write_video(decision_frames(trace), args.video, fps=2)
        print(f"wrote {args.video}")
    return 0


def decision_frames(trace: Trace, size: tuple[float, float] = (6.4, 3.6)) -> np.ndarray:
    """uint8 (n_decisions, H, W, 3): one bar chart per decision of the trace."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = []
    for d in trace.decisions:
        fig, ax = plt.subplots(figsize=size, dpi=100)
        names = [n for n in trace.skills if d.scores.get(n) is not None]
        vals = [d.scores[n] for n in names]
        colours = ["tab:orange" if n == d.chosen else "tab:blue" for n in names]
        ax.barh(names, vals, color=colours)
        if d.greedy_scores:
            ax.scatter([d.greedy_scores.get(n) or 0.0 for n in names], names, marker="|", s=200, color="k",
                       label="greedy E[G]")
            ax.legend(loc="lower right", fontsize=7)
        ax.set_xlim(0, max([1.0, *vals]))
        ax.set_xlabel("value of the skill")
        what = f" → {d.outcome.status}, {d.outcome.steps} steps" if d.outcome is not None else ""
        ax.set_title(f"decision {d.index}: {d.chosen}{what}", fontsize=9)
        fig.tight_layout()
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    return np.stack(frames) if frames else np.zeros((1, 360, 640, 3), np.uint8)


def _check_dim(trace: Trace, dim: int, path: Path) -> None:
    sizes = {len(d.state) for d in trace.decisions if d.outcome is not None}
    sizes |= {len(d.outcome.state_after) for d in trace.decisions if d.outcome is not None}
    sizes |= {len(v) for d in trace.decisions if d.outcome is not None for v in d.predicted.values()}
    if sizes and not 0 <= dim < min(sizes):
        raise InvalidInputError(f"{path}: --dim {dim} is outside the planning state (size {min(sizes)})")
