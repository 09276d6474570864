"""Figures of the random-walk reproduction: the Fig 17 noise heatmap and the baselines beside SMDP-Q."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_heatmap(grid_vals: np.ndarray, grid: list[float], path: Path, n_states: int, n_seeds: int) -> None:
    """Fig 17: mean activations (len(grid), len(grid)) over dynamics noise p (rows) × goal noise q."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.2, 5.2))
    im = ax.imshow(grid_vals, cmap="magma_r", origin="upper")
    ax.set_xticks(range(len(grid)), [f"{g:.2f}" for g in grid])
    ax.set_yticks(range(len(grid)), [f"{g:.2f}" for g in grid])
    ax.set_xlabel("goal-score noise q")
    ax.set_ylabel("dynamics noise p")
    for i in range(len(grid)):
        for j in range(len(grid)):
            v = grid_vals[i, j]
            ax.text(j, i, f"{v:.0f}", ha="center", va="center", fontsize=7,
                    color="white" if v > grid_vals.mean() else "black")
    fig.colorbar(im, ax=ax, label="controller activations to reach the goal")
    ax.set_title(f"Fig 17: {n_states}-state walk, mean of {n_seeds} seeds per cell")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_baselines(baselines: dict, smdp: list[dict], target: float, path: Path) -> None:
    """Mean activations of each baseline (bars) and the SMDP-Q learning curves against the composer's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    names = list(baselines)
    vals = [baselines[n]["mean_activations"] for n in names]
    a.barh(names, vals, color=["tab:red" if n == "composed_eq10" else "tab:gray" for n in names])
    for i, n in enumerate(names):
        a.text(vals[i], i, f" {vals[i]:.1f} ({baselines[n]['success_rate']:.0%})", va="center", fontsize=8)
    a.set_xscale("log")
    a.set_xlabel("mean activations (success rate), log scale")
    a.set_title("100-state walk, noise-free")
    for r in smdp:
        xs, ys = zip(*r["curve"])
        b.plot(xs, ys, alpha=0.7)
    b.axhline(target, color="tab:red", linestyle="--", label="composer x 1.05")
    b.set_yscale("log")
    b.set_xlabel("SMDP Q-learning training episodes")
    b.set_ylabel("greedy mean activations")
    b.legend()
    b.set_title("options baseline must learn what Eq. 10 plans")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
