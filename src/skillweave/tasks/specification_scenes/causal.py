"""Table 4 on the tabletop: Eq. 12-13 on a surrogate with the scenes' own items as interventions, beside the
same interventions judged by the simulated users' true rules."""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from skillweave.tasks.specification_scenes.study import EXPECTED_LINKS, ITEMS, TYPES, StudyConfig

if TYPE_CHECKING:  # the splits hold SpecificationData (torch); annotations only
    from skillweave.specify.tabletop import TabletopSplit


def causal_table(model, test: TabletopSplit, cfg: StudyConfig, out_dir: Path | None, rng: np.random.Generator,
                 name: str = "table4_causal", title: str = "Table 4") -> dict:
    """Table 4 on surrogate ``model`` (random paths from ``rng``); the true rules' table beside it for
    comparison; ``out_dir/name.png`` unless ``out_dir`` is None."""
    from skillweave.specify.causal import CausalConfig, paired_permutation_test, symbol_effects, type_effects
    from skillweave.specify.demonstrators import Z_HIGH, Z_LOW, z_valid
    from skillweave.specify.scenes import DIAG_BAND, Scene, overlay_symbol, random_symbol, symbol_distance

    n = len(test.scenes)
    z = rng.uniform(Z_LOW, Z_HIGH, size=(n * cfg.causal_z_per_scene, 2))
    scene = np.repeat(np.arange(n), cfg.causal_z_per_scene)
    ccfg = CausalConfig(n_permutations=cfg.causal_permutations, seed=cfg.seed)
    added: dict[str, list] = {o: [] for o in ITEMS}  # the symbols each intervention added, for the truth

    def make_overlay(o: str):
        def f(image: np.ndarray, i: int, r: np.random.Generator) -> np.ndarray:
            syms = test.scenes[i].symbols
            for _ in range(200):  # same placement distribution as the scenes' own items
                s = random_symbol(o, "novel", r)
                ends = symbol_distance(np.stack([test.scenes[i].start, test.scenes[i].goal]), [s])
                if abs(s.x - s.y) / np.sqrt(2) <= DIAG_BAND and ends.min() > 0.08 and all(
                    symbol_distance(np.array([[q.x, q.y]]), [s])[0, 0] > q.extent + 0.02 for q in syms
                ):
                    break
            added[o].append((i, s))
            return overlay_symbol(image, s, "novel")
        return f

    def predict(images, zz, sc, t):  # an ensemble's members separately, so Table 4 reports each fit's effect
        if hasattr(model, "predict_members"):
            return model.predict_members(images, zz, t, scene=sc)
        return model.predict_proba(images, zz, t, scene=sc)

    t0 = time.perf_counter()
    sym = symbol_effects(predict, test.images, z, scene, TYPES, {o: make_overlay(o) for o in ITEMS}, ccfg)
    typ = type_effects(predict, test.images, z, scene, TYPES, ccfg)
    # the same interventions judged by the demonstrators' true rules (what the surrogate should match),
    # with the same test: a check that the test recovers the structure when the surrogate is right
    true_p: dict = {t: {} for t in TYPES}
    oracle_p_values: dict = {t: {} for t in TYPES}
    oracle_links: dict = {t: {} for t in TYPES}
    perm_rng = np.random.default_rng(cfg.seed + 1)
    for t in TYPES:
        base = np.array([z_valid(z[scene == i], test.scenes[i], t).mean() for i in range(n)])
        true_p[t]["none"] = float(base.mean())
        for o in ITEMS:
            per = np.array([z_valid(z[scene == i], Scene([*test.scenes[i].symbols, s], "novel"), t).mean()
                            for i, s in added[o]]).reshape(-1, n).mean(0)  # (repeats, scenes) → scenes
            true_p[t][o] = float(per.mean())
            pv = paired_permutation_test(per, base, ccfg.n_permutations, perm_rng)
            oracle_p_values[t][o] = pv
            oracle_links[t][o] = bool(pv < ccfg.alpha and abs(per.mean() - base.mean()) >= ccfg.min_effect)
    recovered = all(sym["links"][t][o] == EXPECTED_LINKS[t][o] for t in TYPES for o in ITEMS)
    if out_dir is not None:
        plot_table4(sym, out_dir, name, title)
    return {
        "p_valid": sym["p_valid"], "links": sym["links"], "p_values": sym["p_values"], "effect": sym["effect"],
        "effect_members": sym["effect_members"],
        "type_effects": typ, "true_p_valid": true_p, "oracle_links": oracle_links,
        "oracle_p_values": oracle_p_values, "expected_links": EXPECTED_LINKS,
        "recovered": recovered, "settings": asdict(ccfg), "seconds": time.perf_counter() - t0,
    }


def plot_table4(sym: dict, out_dir: Path, name: str, title: str) -> None:
    """Table 4 as a (type × intervention) map of E[p(valid)], links starred; ``out_dir/name.png``."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3))
    mat = np.array([[sym["p_valid"][t][c] for c in ("none", *ITEMS)] for t in TYPES])
    ax.imshow(mat, cmap="RdYlGn", vmin=0, vmax=1)
    for r, t in enumerate(TYPES):
        for c, col in enumerate(("none", *ITEMS)):
            bold = col != "none" and sym["links"][t][col]
            ax.text(c, r, f"{mat[r, c]:.2f}" + ("*" if bold else ""), ha="center", va="center",
                    fontweight="bold" if bold else "normal")
    ax.set_xticks(range(5), ["none", *ITEMS])
    ax.set_yticks(range(3), TYPES)
    ax.set_title(f"{title}: E[p(v | x, do(·))] (* = causal link)")
    fig.tight_layout()
    fig.savefig(out_dir / f"{name}.png", dpi=110)
    plt.close(fig)
