"""Measurements of a fitted specification model on the tabletop's novel-item test scenes: the validity map
over z_θ (Fig 29), interpolation between user types, and editing an invalid path (Table 3 / Fig 30)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skillweave.core.results import rate_with_interval
from skillweave.tasks.specification_scenes.study import TYPES

if TYPE_CHECKING:  # the splits hold SpecificationData (torch); annotations only
    from skillweave.specify.tabletop import TabletopSplit


def latent_section(model, test: TabletopSplit, out_dir: Path, rng: np.random.Generator) -> dict:
    """Fig 29: p(valid | z_θ) over the z_θ plane per user type on test scene 0 beside the true boundary, and
    sampled valid bundles; ``out_dir/fig29_latent.png``."""
    import matplotlib.pyplot as plt

    from skillweave.specify.demonstrators import z_valid

    scene_i = 0
    sc, img = test.scenes[scene_i], test.images[scene_i]
    g = np.linspace(model.z_low[0], model.z_high[0], 61)
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    res: dict = {"scene": scene_i, "types": {}}
    fig, axes = plt.subplots(2, 3, figsize=(12, 8))
    for j, t in enumerate(TYPES):
        p = model.predict_proba(img, grid, t)
        truth = z_valid(grid, sc, t)
        zs, bundle = model.sample_valid(img, t, 300, rng)
        res["types"][t] = {
            "frac_valid_model": float((p > 0.5).mean()), "frac_valid_true": float(truth.mean()),
            "agreement": float(((p > 0.5) == truth).mean()), "n_samples": len(zs),
            "n_bundles": len(set(bundle.tolist()) - {-1}),
            "samples_valid_true": float(z_valid(zs, sc, t).mean()) if len(zs) else None,
        }
        ax = axes[0, j]
        ax.imshow(p.reshape(61, 61), origin="lower", extent=[g[0], g[-1], g[0], g[-1]], vmin=0, vmax=1,
                  cmap="RdYlGn")
        ax.contour(g, g, truth.reshape(61, 61).astype(float), levels=[0.5], colors="k", linewidths=1)
        if len(zs):
            ax.scatter(zs[:, 0], zs[:, 1], c=bundle, s=4, cmap="tab10")
        ax.set_title(f"{t}: p(valid | z_θ) (black: true boundary)")
        ax.set_xlabel("z_θ x")
        ax.set_ylabel("z_θ y")
        ax = axes[1, j]
        ax.imshow(img, extent=[0, 1, 0, 1])
        for zi in zs[:40]:
            path = model.path(zi)
            ax.plot(path[:, 0], path[:, 1], lw=0.6, alpha=0.6)
        ax.set_title(f"{t}: sampled valid trajectories")
    fig.tight_layout()
    fig.savefig(out_dir / "fig29_latent.png", dpi=110)
    plt.close(fig)
    return res


def interpolation_section(model, test: TabletopSplit, weights: Sequence[float], n_scenes: int, out_dir: Path,
                          rng: np.random.Generator) -> dict:
    """Blend the type conditioning careful → aggressive (``weights`` of aggressive) on the first ``n_scenes``
    test scenes: validity of the samples under each true rule and their length; ``fig4_interpolation.png``."""
    import matplotlib.pyplot as plt

    from skillweave.specify.demonstrators import z_valid

    rows = []
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(test.images[0], extent=[0, 1, 0, 1])
    colours = plt.cm.viridis(np.linspace(0, 1, len(weights)))
    for w, col in zip(weights, colours):
        blend = {"careful": 1 - w, "aggressive": w}
        valid_under = {t: [] for t in TYPES}
        lengths = []
        for i in range(min(n_scenes, len(test.scenes))):
            zs, _ = model.sample_valid(test.images[i], blend, 100, rng)
            if not len(zs):
                continue
            for t in TYPES:
                valid_under[t].append(float(z_valid(zs, test.scenes[i], t).mean()))
            paths = model.path(zs, 60)
            lengths.append(float(np.linalg.norm(np.diff(paths, axis=1), axis=-1).sum(-1).mean()))
            if i == 0:
                for zi in zs[:15]:
                    p = model.path(zi)
                    ax.plot(p[:, 0], p[:, 1], color=col, lw=0.8, alpha=0.7)
        rows.append({"weight_aggressive": w, "mean_length": float(np.mean(lengths)) if lengths else None,
                     "valid_under": {t: float(np.mean(v)) if v else None for t, v in valid_under.items()}})
    ax.set_title("careful (purple) → aggressive (yellow)")
    fig.savefig(out_dir / "fig4_interpolation.png", dpi=110)
    plt.close(fig)
    return {"blend": "careful→aggressive", "rows": rows}


def editing_section(model, test: TabletopSplit, starts: int, steps: int, out_dir: Path,
                    rng: np.random.Generator) -> dict:
    """Table 3 / Fig 30: ``steps`` gradient steps on z_θ from ``starts`` invalid starts per test scene and
    type, judged by the true rule (success rate with its Wilson interval); ``fig30_editing.png``."""
    import matplotlib.pyplot as plt

    from skillweave.specify.demonstrators import Z_HIGH, Z_LOW, z_valid

    success: dict[str, list[bool]] = {t: [] for t in TYPES}
    examples = []
    for i, sc in enumerate(test.scenes):
        for t in TYPES:
            cand = rng.uniform(Z_LOW, Z_HIGH, size=(400, 2))
            bad = cand[~z_valid(cand, sc, t)][: starts]
            if not len(bad):
                continue
            path = model.edit(test.images[i], bad, t, steps=steps)
            ok = z_valid(path[-1], sc, t)
            success[t] += ok.tolist()
            if len(examples) < 3 and t == "careful":
                examples.append((i, bad[0]))
    res = {t: float(np.mean(v)) if v else None for t, v in success.items()}
    res_n = {t: len(v) for t, v in success.items()}
    for t, v in success.items():
        res[f"{t}_wilson95"] = rate_with_interval(int(np.sum(v)), len(v))["success_rate_wilson95"]
    fig, axes = plt.subplots(len(examples), 3, figsize=(10, 3.4 * len(examples)), squeeze=False)
    for r, (i, z0) in enumerate(examples):
        for c, t in enumerate(TYPES):
            ax = axes[r, c]
            ax.imshow(test.images[i], extent=[0, 1, 0, 1])
            path = model.edit(test.images[i], z0[None], t, steps=steps)[:, 0]
            cols = plt.cm.Blues(np.linspace(0.35, 1.0, len(path)))[::-1]
            for zi, col in zip(path[:: max(1, len(path) // 10)], cols[:: max(1, len(path) // 10)]):
                p = model.path(zi)
                ax.plot(p[:, 0], p[:, 1], color=col, lw=1)
            ok = bool(z_valid(path[-1], test.scenes[i], t)[0])
            ax.set_title(f"scene {i}, {t}: {'valid' if ok else 'invalid'}")
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(out_dir / "fig30_editing.png", dpi=110)
    plt.close(fig)
    return {**res, "n": res_n}
