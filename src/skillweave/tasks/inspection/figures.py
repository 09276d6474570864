"""Figures of the inspection reproduction (thesis Fig 36, Fig 38) and the video of an LfII demonstration."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.tasks.inspection.env import N_PARTS, PART_NAMES, PART_RGBA

_ORANGE = np.array([255, 140, 0], np.uint8)


def fig36(runs: Sequence[dict[str, Any]], variants: Sequence[str], strategies: Sequence[str], path: Path) -> Path:
    """The demonstrations of each (variant, strategy) run in the table plane, intervened steps in orange, parts
    in their colours. A run has ``figure`` = {xy: per demo (T + 1, 2), pushed: per demo (T,), parts: (T0, 4, 2)}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nv, ns = len(variants), len(strategies)
    fig, axes = plt.subplots(nv, ns, figsize=(4 * ns, 4 * nv), squeeze=False)
    for o in runs:
        ax = axes[variants.index(o["variant"]), strategies.index(o["strategy"])]
        for p, pushed in zip(o["figure"]["xy"], o["figure"]["pushed"]):
            p, pushed = np.array(p), np.array(pushed, bool)
            ax.plot(p[:, 1], p[:, 0], lw=0.7, color="0.4")
            ax.scatter(p[:-1][pushed, 1], p[:-1][pushed, 0], s=3, color="tab:orange", zorder=3)
        parts = np.array(o["figure"]["parts"])
        for k in range(N_PARTS):
            ax.plot(parts[:, k, 1], parts[:, k, 0], ".", ms=4, color=PART_RGBA[k, :3])
        ax.set_title(f"{o['variant']} · {o['strategy']}: coverage {o['coverage_cells_1cm']} cells (1 cm)", fontsize=8)
        ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig38(rows: Sequence[dict[str, Any]], path: Path, per_row: int = 8) -> Path:
    """Decoded node centres with the Q&A answers, one row per run: ``figure["nodes"]`` = [(node, answer, image)]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(rows), per_row, figsize=(1.5 * per_row, 1.9 * len(rows)), squeeze=False)
    for r, o in enumerate(rows):
        for c in range(per_row):
            ax = axes[r, c]
            ax.axis("off")
            if c < len(o["figure"]["nodes"]):
                i, answer, img = o["figure"]["nodes"][c]
                ax.imshow(np.asarray(img, np.uint8))
                ax.set_title(f"{o['variant']} node {i}\n{answer or 'not salient'}", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def demo_video(frames: np.ndarray, intervened: np.ndarray, n_visited: np.ndarray, path: Path,
               title: str) -> dict[str, Any]:
    """MP4 (and a frame-strip PNG beside it) of one demonstration: frames (T + 1, H, W, 3) uint8 (wrist |
    overview), ``intervened`` (T,) the steps the robot pushed (those frames get an orange border and a caption),
    ``n_visited`` (T + 1,) parts inspected so far. Returns the file names and the pushed frame count."""
    from skillweave.data.video import frame_strip, write_video

    frames = np.array(frames, np.uint8)
    pushed = np.concatenate([[False], np.asarray(intervened, bool)])  # frame t + 1 shows the result of step t
    if len(pushed) != len(frames) or len(n_visited) != len(frames):
        raise ValueError(f"{len(frames)} frames for {len(intervened)} steps and {len(n_visited)} visit counts")
    b = max(2, frames.shape[1] // 40)
    for f in frames[pushed]:
        f[:b], f[-b:], f[:, :b], f[:, -b:] = _ORANGE, _ORANGE, _ORANGE, _ORANGE
    captions = []
    for t, (p, k) in enumerate(zip(pushed, np.asarray(n_visited).round().astype(int))):
        nxt = PART_NAMES[k] if k < N_PARTS else "all inspected, holding"
        captions.append(f"{title}  step {t}\nnext: {nxt}" + ("\nROBOT INTERVENES" if p else ""))
    write_video(frames, path, fps=10, captions=captions, scale=2)
    strip = path.with_name(path.stem + "_strip.png")
    idx = np.unique(np.concatenate([np.linspace(0, len(frames) - 1, 6).round(), np.flatnonzero(pushed)[:2]]))
    frame_strip(frames[idx.astype(int)], strip, n=len(idx), captions=[captions[int(i)] for i in idx])
    return {"video": path.name, "strip": strip.name, "frames": len(frames), "pushed_frames": int(pushed.sum())}


__all__ = ["demo_video", "fig36", "fig38"]
