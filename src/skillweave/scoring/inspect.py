"""``skillweave inspect gse``: Goal Score Estimator diagnostics on held-out demonstrations.

Spearman ρ between the predicted mean and the true progress t/(T−1), coverage of the MDN's central
90 % interval, NLL, and a trace plot per demonstration.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import Episode
from skillweave.scoring.gse import GoalScoreEstimator
from skillweave.scoring.metrics import coverage, mixture_interval, mixture_nll, spearman


def gse_metrics(gse: GoalScoreEstimator, episodes: Sequence[Episode]) -> dict[str, Any]:
    """Held-out metrics over all frames of ``episodes`` (which must hold the estimator's features)."""
    keys = gse.config.feature_keys
    x = {k: np.concatenate([e[k] for e in episodes]) for k in keys}
    y = np.concatenate([e.progress() for e in episodes])
    dist = gse.distribution(x)
    pred = np.clip(dist.mean(), 0, 1)
    per_demo, i = [], 0
    for e in episodes:
        per_demo.append(spearman(pred[i : i + len(e)], y[i : i + len(e)]))
        i += len(e)
    return {
        "spearman_heldout": spearman(pred, y),
        "spearman_per_demo": per_demo,
        "coverage_90": coverage(dist, y, 0.9),
        "nll_heldout": mixture_nll(dist, y),
        "mae_heldout": float(np.abs(pred - y).mean()),
        "n_frames": len(y),
        "n_demos": len(episodes),
    }


def plot_gse_traces(gse: GoalScoreEstimator, episodes: Sequence[Episode], path: str | Path) -> Path:
    """One panel per demonstration: predicted mean and 90 % interval against t/(T−1)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = gse.config.feature_keys
    fig, axes = plt.subplots(1, len(episodes), figsize=(3 * len(episodes), 2.8), squeeze=False)
    for ax, e in zip(axes[0], episodes):
        dist = gse.distribution({k: e[k] for k in keys})
        lo, hi = mixture_interval(dist, 0.9)
        t = np.arange(len(e))
        ax.fill_between(t, np.clip(lo, 0, 1), np.clip(hi, 0, 1), alpha=0.3, label="90% interval")
        ax.plot(t, np.clip(dist.mean(), 0, 1), label="GSE mean")
        ax.plot(t, e.progress(), "k--", label="t/(T-1)")
        ax.set_xlabel("frame")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel("progress")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"Goal Score Estimator on held-out demonstrations ({', '.join(keys)})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def add_latents(
    episodes: Sequence[Episode], encode: Callable[[np.ndarray], np.ndarray], image_key: str, latent_key: str
) -> list[Episode]:
    """Episodes with ``latent_key`` = ``encode(images)`` added (for estimators over VAE latents)."""
    return [Episode({**e.features, latent_key: encode(e[image_key])}, e.metadata) for e in episodes]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", type=Path, required=True, help="GSE checkpoint folder")
    parser.add_argument("--episodes", type=Path, required=True,
                        help="held-out demonstrations: skillweave folder, LeRobot v3 folder or robomimic file")
    parser.add_argument(
        "--vae",
        type=Path,
        default=None,
        help="VAE checkpoint, when the GSE reads latents that the episodes do not hold",
    )
    parser.add_argument("--image-key", default="observation.images.top", help="images the VAE encodes")
    parser.add_argument("--out", type=Path, default=Path("outputs/inspect-gse"))


def main(args: argparse.Namespace) -> int:
    from skillweave.data import load_dataset

    gse = GoalScoreEstimator.load(args.model)
    episodes = load_dataset(args.episodes)
    missing = [k for k in gse.config.feature_keys if k not in episodes[0].features]
    if missing and args.vae is not None:
        from skillweave.representation.vae import VAE

        vae = VAE.load(args.vae)
        for k in missing:
            episodes = add_latents(episodes, vae.encode, args.image_key, k)
    metrics = gse_metrics(gse, episodes)
    args.out.mkdir(parents=True, exist_ok=True)
    plot_gse_traces(gse, episodes, args.out / "gse-traces.png")
    (args.out / "gse-metrics.json").write_text(json.dumps(metrics, indent=2))
    print(json.dumps(metrics, indent=2))
    print(f"wrote {args.out / 'gse-traces.png'}")
    return 0
