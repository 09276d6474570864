"""Table 4 over data randomisations: how often the causal analysis finds each link, before and after the
simulated users answer isolating queries (``skillweave.specify.queries``).

The ``specifications`` reproduction shows Table 4 for one data set. Whether a harmless item gets a link
there depends on chance correlations in that set's 200 demonstrations per type (docs/specify.md), so this
experiment repeats the analysis on ``seeds`` data randomisations and reports, per (type, item), the
fraction of data sets with a link, the effects per data set, and the confound behind them: the fraction of
each type's training paths near an item that its user called valid.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from skillweave.core.results import SeedSplit, rate_with_interval, write_results
from skillweave.specify.causal import twin_rng
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.specification_scenes import study
from skillweave.tasks.specification_scenes.causal import causal_table

NEAR = 0.04  # "a path near an item": within the users' clearance (table units)


@dataclass
class Config:
    """Data randomisations seed_offset, seed_offset + 1, ...; the study's settings (``base``) as in the
    ``specifications`` reproduction.

    Design seeds: the ``specifications`` reproduction's (the 1200 surrogate steps were chosen on data seed 0, the
    query protocol on 0 and 1000-1008; the pre-issue-17 runs were on 1000-1009).
    """

    seeds: int = 10
    seed_offset: int = study.FIG28_OFFSET
    design_seeds: tuple[int, ...] = study.DESIGN_SEEDS
    base: study.StudyConfig = field(default_factory=study.StudyConfig)


def make_config(quick: bool, seeds: int | None) -> Config:
    base = study.StudyConfig(**study.QUICK_STUDY) if quick else study.StudyConfig()
    cfg = Config(seeds=2 if quick else 10, base=base)
    if seeds is not None:
        cfg.seeds = seeds
    seed_split(cfg)  # disjoint, or a clear error before any work
    return cfg


def seed_split(cfg: Config) -> SeedSplit:
    """Design data seeds and the evaluation data seeds this config runs."""
    return SeedSplit(tuple(cfg.design_seeds), tuple(cfg.seed_offset + s for s in range(cfg.seeds)),
                     note="data seeds: each makes a data randomisation and seeds its surrogate's fits (model seeds "
                     "s, s + 100, ...), its causal test's random paths (s) and its queries (s + 2)")


def seed_cell(seed: int, cfg: Config) -> dict:
    """Table 4 (3-fit surrogate) for data seed ``seed``, then again after the queries are answered."""
    import torch

    from skillweave.specify.queries import near_item_overlap

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    c = replace(cfg.base, seed=seed)
    train, test = study.tabletop_data(seed, c)
    rng = np.random.default_rng(seed)
    again = twin_rng(rng)
    before = causal_table(study.fit_surrogate(train.all(), c), test, c, None, rng)
    data, asked = study.answer_queries(train, c)
    after = causal_table(study.fit_surrogate(data, c), test, c, None, again)
    keep = ("links", "effect", "effect_members", "p_values", "recovered")
    overlap = near_item_overlap(train.scenes, train.all(), NEAR)
    confound = {t: {o: [overlap[t][o]["n"], overlap[t][o]["valid"]] for o in study.ITEMS} for t in study.TYPES}
    return {"seed": seed, "before": {k: before[k] for k in keep}, "after": {k: after[k] for k in keep},
            "queries": asked, "near_item_valid": confound, "near_item_overlap": overlap,
            "seconds": time.perf_counter() - t0}


def _plot(summary: dict, cells: list[dict], out_dir: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), gridspec_kw={"width_ratios": [1, 1, 1.3]})
    for ax, when in zip(axes[:2], ("before", "after")):
        mat = np.array([[summary[when]["link_rate"][t][o] for o in study.ITEMS] for t in study.TYPES])
        ax.imshow(mat, cmap="Greys", vmin=0, vmax=1.6)
        for r, t in enumerate(study.TYPES):
            for k, o in enumerate(study.ITEMS):
                want = study.EXPECTED_LINKS[t][o]
                ax.text(k, r, f"{mat[r, k]:.0%}" + (" ✓" if want else ""), ha="center", va="center",
                        color="black")
        ax.set_xticks(range(len(study.ITEMS)), study.ITEMS)
        ax.set_yticks(range(len(study.TYPES)), study.TYPES)
        n_rec = summary[when]["recovered"]
        ax.set_title(f"links found, {when} queries\n(structure recovered in {n_rec}/{len(cells)} data sets; ✓ = true)",
                     fontsize=10)
    ax = axes[2]
    x = [c["near_item_valid"]["normal"]["plate"][1] for c in cells]
    for when, m in (("before", "o"), ("after", "s")):
        y = np.array([c[when]["effect"]["normal"]["plate"] for c in cells])
        fits = [c[when]["effect_members"]["normal"]["plate"] for c in cells]
        span = np.array([[yi - min(f), max(f) - yi] for yi, f in zip(y, fits)]).T  # each fit's own effect
        ax.errorbar(x, y, yerr=span, fmt=m, capsize=2, label=f"{when} queries (bars: range over the fits)")
    ax.axhspan(-0.05, 0.05, color="green", alpha=0.1, label="|Δ| < 0.05 (no link)")
    ax.set_xlabel("normal's training paths near a plate: fraction valid")
    ax.set_ylabel("Δ p(valid), normal, do(add plate)")
    ax.legend(fontsize=8)
    ax.set_title("the spurious plate effect follows the data's confound")
    fig.tight_layout()
    fig.savefig(out_dir / "table4_links_over_seeds.png", dpi=110)
    plt.close(fig)


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict:
    """One cell per data seed; link rates, effects and the confound statistic in ``specification-links.json``."""
    import matplotlib

    matplotlib.use("Agg")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    split = seed_split(config)
    seeds = list(split.evaluation)
    cells = run_cells(seed_cell, [{"seed": s, "cfg": config} for s in seeds], backend, desc="specification-links")
    summary: dict = {}
    for when in ("before", "after"):
        summary[when] = {
            "link_rate": {t: {o: float(np.mean([c[when]["links"][t][o] for c in cells])) for o in study.ITEMS}
                          for t in study.TYPES},
            "effect_mean": {t: {o: float(np.mean([c[when]["effect"][t][o] for c in cells])) for o in study.ITEMS}
                            for t in study.TYPES},
            "recovered": int(sum(c[when]["recovered"] for c in cells)),
            # over data sets: the fraction with a link (or recovered), with its 95% Wilson interval
            "link_rate_wilson95": {t: {o: rate_with_interval(sum(c[when]["links"][t][o] for c in cells),
                                                             len(cells))["success_rate_wilson95"]
                                       for o in study.ITEMS} for t in study.TYPES},
            **rate_with_interval(sum(c[when]["recovered"] for c in cells), len(cells), "recovered_rate"),
            "n_training_seeds": len(cells),
        }
    _plot(summary, cells, out_dir)
    results = {"summary": summary, "per_seed": cells, "expected_links": study.EXPECTED_LINKS,
               "queries_settings": cells[0]["queries"]["settings"] if cells else None}
    write_results(out_dir, "specification-links", results, config=asdict(config), seeds=split.to_json(),
                  durations={"wall": time.perf_counter() - t0,
                             "cells_cpu": float(sum(c["seconds"] for c in cells))})
    return results
