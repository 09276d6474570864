"""``skillweave inspect dynamics``: n-step latent prediction error of a skill's dynamics against the
copy-last-state baseline, and a PNG grid of decoded predicted futures next to the real frames."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.dynamics.metrics import nstep_errors
from skillweave.dynamics.mlp import MLPDynamics
from skillweave.representation.vae import VAE


def strided(seqs: Sequence[np.ndarray], stride: int, pad: int) -> list[np.ndarray]:
    """Sub-sequences at the dynamics step (every ``stride`` frames), padded with ``pad`` steps of the final
    state: after a skill ends the world stays put, which is what its dynamics model predicts."""
    out = []
    for z in seqs:
        zp = np.concatenate([z, np.repeat(z[-1:], pad * stride, axis=0)])
        out += [zp[o::stride] for o in range(stride)]
    return out


def dynamics_error(
    model: MLPDynamics, latent_seqs: Sequence[np.ndarray], stride: int, n_steps: int, seed: int = 0
) -> dict[str, Any]:
    """n-step error (sample mean of 16) vs copy-last on held-out latent trajectories of the skill."""
    return nstep_errors(model, strided(latent_seqs, stride, n_steps), n_steps, 16, np.random.default_rng(seed))


def plot_predictions(
    vae: VAE,
    models: dict[str, MLPDynamics],
    image_seqs: dict[str, np.ndarray],
    stride: int,
    n_steps: int,
    path: str | Path,
) -> Path:
    """Per skill: a row of real frames every ``stride`` steps and a row of decoded predicted futures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(models)
    fig, axes = plt.subplots(
        2 * len(names), n_steps + 1, figsize=(1.3 * (n_steps + 1), 2.6 * len(names)), squeeze=False
    )
    for r, name in enumerate(names):
        imgs = image_seqs[name]
        imgs = np.concatenate([imgs, np.repeat(imgs[-1:], n_steps * stride, axis=0)])
        z0 = vae.encode(imgs[:1])
        pred = models[name].sample(z0, n_steps, 16, np.random.default_rng(0))[0].mean(0)  # (n, d)
        dec = vae.decode(np.concatenate([z0, pred]))
        for j in range(n_steps + 1):
            axes[2 * r][j].imshow(imgs[j * stride])
            axes[2 * r + 1][j].imshow(dec[j])
            for a in (axes[2 * r][j], axes[2 * r + 1][j]):
                a.set_xticks([])
                a.set_yticks([])
        axes[2 * r][0].set_ylabel(f"{name}\nreal", fontsize=7)
        axes[2 * r + 1][0].set_ylabel("predicted", fontsize=7)
    fig.suptitle(f"decoded n-step predictions (1 step = {stride} env steps; column 0: reconstruction)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vae", type=Path, required=True, help="VAE checkpoint folder")
    parser.add_argument("--dynamics", type=Path, required=True, help="MLPDynamics checkpoint folder of one skill")
    parser.add_argument("--episodes", type=Path, required=True,
                        help="that skill's rollouts: skillweave folder, LeRobot v3 folder or robomimic file")
    parser.add_argument("--image-key", default="observation.images.top")
    parser.add_argument("--stride", type=int, default=3, help="env steps per dynamics step")
    parser.add_argument("--n-steps", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("outputs/inspect-dynamics"))


def main(args: argparse.Namespace) -> int:
    from skillweave.data import load_dataset

    vae = VAE.load(args.vae)
    model = MLPDynamics.load(args.dynamics)
    episodes = load_dataset(args.episodes, keys=[args.image_key])
    latents = [vae.encode(e[args.image_key]) for e in episodes]
    err = dynamics_error(model, latents, args.stride, args.n_steps)
    args.out.mkdir(parents=True, exist_ok=True)
    name = args.dynamics.name
    plot_predictions(
        vae,
        {name: model},
        {name: episodes[0][args.image_key]},
        args.stride,
        args.n_steps,
        args.out / "dynamics-predictions.png",
    )
    (args.out / "dynamics-metrics.json").write_text(json.dumps(err, indent=2))
    print(json.dumps(err, indent=2))
    print(f"wrote {args.out / 'dynamics-predictions.png'}")
    return 0
