"""Figures and videos of the LfII reproduction on the 2-D task: Fig 35 (nodes kept by salience), a Fig 36-style
plot of the demonstrations with interventions and the pruned graph, and MP4s of recorded demonstrations."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.envs.navigation2d import NavigationTask
from skillweave.tasks.navigation2d.render import MapView, render_frame

XLIM = (-0.5, 4 * np.pi + 0.5)


def _discs(ax: Any, task: NavigationTask) -> None:
    from matplotlib.patches import Circle

    for tx, ty in task.targets:
        ax.add_patch(Circle((tx, ty), task.radius, color="tab:red", alpha=0.6))


def salience_figure(firsts: dict[str, dict[str, Any]], path: Path) -> Path:
    """Fig 35: per strategy (column) all nodes, the salient ones of option 1 and of option 2; true regions red.

    Args:
        firsts: strategy -> cell output holding ``figure`` (centers, radii) and, if run, ``salience``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    task, names = NavigationTask(), list(firsts)
    rows = ("all nodes", "salient: option 1 (avoidance)", "salient: option 2 (Q&A)")
    fig, axes = plt.subplots(3, len(names), figsize=(4.2 * len(names), 5.0), squeeze=False)
    for j, s in enumerate(names):
        c, fg = firsts[s], firsts[s]["figure"]
        flags = [np.ones(len(fg["radii"]), bool)]
        for opt in ("option1", "option2"):
            none = np.zeros(len(fg["radii"]), bool)
            flags.append(np.array(c["salience"][opt]["salient"]) if "salience" in c else none)
        for i, keep in enumerate(flags):
            ax = axes[i, j]
            for (cx, cy), r, k in zip(fg["centers"], fg["radii"], keep):
                if k:
                    ax.add_patch(Circle((cx, cy), r, color="tab:blue", alpha=0.25))
            _discs(ax, task)
            ax.set_xlim(*XLIM)
            ax.set_ylim(-2.2, 2.2)
            ax.set_aspect("equal")
            ax.set_title(f"{s}: {rows[i]} ({int(np.sum(keep))})", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def demonstrations_figure(firsts: dict[str, dict[str, Any]], path: Path) -> Path:
    """Fig 36-style: per strategy the demonstrations (orange: intervened steps) and the pruned graph (Fig 33 G₂)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    task, names = NavigationTask(), list(firsts)
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False)
    for j, s in enumerate(names):
        fg = firsts[s]["figure"]
        ax = axes[0, j]
        for d in fg["demos"]:
            xy, pushed = np.array(d["xy"]), np.array(d["intervened"], bool)
            ax.plot(xy[:, 0], xy[:, 1], lw=0.7, color="0.4")
            seg = np.flatnonzero(pushed)
            ax.scatter(xy[seg, 0], xy[seg, 1], s=3, color="tab:orange", zorder=3)
        _discs(ax, task)
        ax.set_title(f"{s}: demonstrations (orange: intervened)", fontsize=8)
        ax = axes[1, j]
        centers = np.array(fg["centers"])
        for a, b in fg["adjacency"]:
            ax.plot(centers[[a, b], 0], centers[[a, b], 1], lw=0.5, color="tab:green")
        ax.scatter(centers[:, 0], centers[:, 1], s=6, color="tab:blue")
        ax.set_title(f"{s}: pruned graph ({len(fg['adjacency'])} edges)", fontsize=8)
        for ax in axes[:, j]:
            ax.set_aspect("equal")
            ax.set_xlim(*XLIM)
            ax.set_ylim(-2.5, 2.5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def demonstration_frames(record: dict[str, Any], task: NavigationTask, width: int = 384) -> np.ndarray:
    """Top-down frames (T+1, H, W, 3) uint8 of a :func:`~.evaluation.demonstration_record`; a pushed step
    draws the push (executed − commanded step) as an orange arrow and halo."""
    view = MapView(task, width)
    obs = np.asarray(record["observations"])
    cmd, exe = np.asarray(record["commands"]), np.asarray(record["executed"])
    pushed = np.asarray(record["intervened"], bool)
    frames = []
    for t in range(obs.shape[0]):
        i = min(t, len(cmd) - 1)
        push = exe[i] - cmd[i] if t < len(cmd) and pushed[i] else None
        img = render_frame(task, view, obs[t, :2], int(obs[t, 2]), obs[: t + 1, :2], cmd[i] if t < len(cmd) else None,
                           push)
        frames.append(np.asarray(img))
    return np.stack(frames)


def demonstration_captions(record: dict[str, Any], title: str) -> list[str]:
    """One caption per frame: title, step, Δπ and whether the robot is pushing (ASCII: Pillow's default font)."""
    pushed, align = record["intervened"], record["alignment"]
    out = []
    for t in range(len(record["observations"])):
        i = min(t, len(pushed) - 1)
        a = align[i] if t < len(pushed) else None
        state = "ROBOT PUSHES" if t < len(pushed) and pushed[i] else ""
        out.append(f"{title}  step {t}  d_pi {'-' if a is None else f'{a:.3f}'}  {state}")
    return out


def demonstration_videos(records: dict[str, dict[str, Any]], out_dir: Path, stem: str,
                         strip_of: Sequence[str] = ()) -> list[str]:
    """An MP4 per record (name -> :func:`~.evaluation.demonstration_record`) as ``{stem}_{name}.mp4``;
    a frame-strip PNG beside each name in ``strip_of``. Returns the file names written."""
    from skillweave.data.video import frame_strip, write_video

    task, names = NavigationTask(), []
    for name, rec in records.items():
        frames = demonstration_frames(rec, task)
        captions = demonstration_captions(rec, name)
        path = out_dir / f"{stem}_{name}.mp4"
        write_video(frames, path, fps=20, captions=captions, scale=2)
        names.append(path.name)
        if name in strip_of:
            pushed = np.flatnonzero(rec["intervened"])
            # the strip spans the first push and the recovery after it, where the nudge is visible
            lo = int(pushed[0]) - 5 if len(pushed) else 0
            sel = slice(max(lo, 0), max(lo, 0) + 40)
            frame_strip(frames[sel], path.with_suffix(".png"), n=4, captions=captions[sel], scale=2)
            names.append(path.with_suffix(".png").name)
    return names
