"""Chapter 4 reproduction: Fig 28-31, Tables 3-5, interpolation between specifications.

Sections (each a key of the results JSON):
* ``accuracy``: Fig 28, validity accuracy on novel-item test scenes vs training trajectories per scene
  for the full / AE / classifier specification models and the MaxEnt-IRL baseline, over data
  randomisations (mean, quartiles).
* ``latent``: Fig 29, validity over the z_θ plane per user type for one scene + sampled bundles.
* ``interpolation``: blend the type conditioning careful → aggressive; validity of the samples.
* ``editing``: Table 3 / Fig 30, 30 gradient steps on z_θ from an invalid start; judged by the rule.
* ``causal``: Table 4, Eq. 12-13 with permutation tests; the link matrix. ``causal.after_queries``: the
  same analysis after the simulated users labelled isolating queries (``specify.queries``).
* ``rules``: Table 5 / Fig 31, CP-SAT envelopes on the drill workbench; a cost map and a planned path.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from skillweave.core.results import SeedSplit, quartiles, write_results
from skillweave.specify.causal import twin_rng
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.specification_scenes.causal import causal_table
from skillweave.tasks.specification_scenes.metrics import editing_section, interpolation_section, latent_section
from skillweave.tasks.specification_scenes.rules import rules_section
from skillweave.tasks.specification_scenes.study import (
    DESIGN_SEEDS,
    FIG28_OFFSET,
    QUICK_STUDY,
    TYPES,
    StudyConfig,
    answer_queries,
    fit_surrogate,
    model_config,
    tabletop_data,
)


@dataclass
class Config(StudyConfig):
    """Sizes of every section (the data, model and causal settings: :class:`StudyConfig`'s); ``quick``
    changes only counts, never the models or the code path."""

    seeds: int = 10  # data randomisations for Fig 28
    per_scene: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8, 9)
    variants: tuple[str, ...] = ("full", "ae", "classifier", "irl")
    edit_steps: int = 30
    edit_starts: int = 2  # invalid initial trajectories per test scene and type
    interp_weights: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    interp_scenes: int = 10
    rules_examples: tuple[int, ...] = (2, 5, 10, 20, 40)
    seed_offset: int = FIG28_OFFSET  # Fig 28's data randomisations: seed_offset, seed_offset + 1, ...
    design_seeds: tuple[int, ...] = DESIGN_SEEDS
    extra: dict = field(default_factory=dict)


def make_config(quick: bool, seeds: int | None) -> Config:
    # quick: 4 of the 9 counts (6 until round 8, when Table 4's longer surrogate fits needed the time); each
    # count's fit is seeded on its own, so they equal those of a 9-count quick sweep
    cfg = Config(seeds=2, per_scene=(1, 2, 5, 9), interp_scenes=5, rules_examples=(2, 10, 40),
                 **QUICK_STUDY) if quick else Config()
    if seeds is not None:
        cfg.seeds = seeds
    seed_split(cfg)  # disjoint, or a clear error before any work
    return cfg


def seed_split(cfg: Config) -> SeedSplit:
    """Design data seeds (``cfg.design_seeds``) and the evaluation data seeds this config runs, by role."""
    roles = {"main_model": [cfg.seed], "fig28": [cfg.seed_offset + s for s in range(cfg.seeds)]}
    return SeedSplit(
        tuple(cfg.design_seeds), (cfg.seed, *roles["fig28"]),
        note="data seeds: each makes a data randomisation (training scenes + novel-item test scenes) and seeds "
        "the model fitted on it; main_model's seed s also draws the section streams s + 1 (CP-SAT) and s + 2 "
        "(queries), and the surrogate's model seeds s, s + 100, ...",
        roles=roles,
    )


def _accuracy(predict, test) -> float:
    """Mean over user types of the accuracy on that type's test demonstrations."""
    data = test.all()
    types = np.array(data.user_type)
    accs = []
    for t in TYPES:
        sel = types == t
        p = predict(test.images, data.z[sel], t, data.scene[sel])
        accs.append(float(((p > 0.5) == data.valid[sel]).mean()))
    return float(np.mean(accs))


def accuracy_cell(seed: int, variant: str, cfg: Config) -> dict:
    """Fig 28 cell: one data randomisation, one model kind, every trajectories-per-scene count."""
    import torch

    from skillweave.specify.irl import MaxEntIRL
    from skillweave.specify.model import SpecificationModel

    torch.set_num_threads(1)
    train, test = tabletop_data(seed, cfg)
    out, t0 = [], time.perf_counter()
    for k in cfg.per_scene:
        data = train.subset(k, np.random.default_rng(seed * 1000 + k))
        if variant == "irl":
            irl = MaxEntIRL().fit(data)
            out.append(_accuracy(irl.predict_proba, test))
        else:
            m = SpecificationModel(model_config(seed, variant, cfg)).fit(data)
            out.append(_accuracy(lambda im, z, t, sc, m=m: m.predict_proba(im, z, t, scene=sc), test))
    return {"seed": seed, "variant": variant, "accuracy": out, "seconds": time.perf_counter() - t0}


# --- driver -----------------------------------------------------------------------------------------------------
def _fig28(acc: dict, cfg: Config, out_dir: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for v, d in acc.items():
        ax.plot(cfg.per_scene, d["mean"], marker="o", label=v)
        ax.fill_between(cfg.per_scene, d["q1"], d["q3"], alpha=0.2)
    ax.set_xlabel("training trajectories per scene")
    ax.set_ylabel("accuracy on novel-item test scenes")
    ax.set_title(f"Fig 28 ({cfg.seeds} data randomisations)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_dir / "fig28_accuracy.png", dpi=110)
    plt.close(fig)


def _on_counts_1_to_9(acc: dict, per_scene: tuple[int, ...]) -> dict:
    """Accuracy lists indexed by trajectories per scene 1, 2, …, 9 (``None`` where a count was not run)."""
    counts = list(range(1, max(9, *per_scene) + 1))

    def on(xs: list) -> list:
        return [xs[per_scene.index(k)] if k in per_scene else None for k in counts]

    return {v: {"mean": on(a["mean"]), "q1": on(a["q1"]), "median": on(a["median"]), "q3": on(a["q3"]),
                "per_seed": [on(r) for r in a["per_seed"]], "per_scene": counts,
                "n_training_seeds": a["n_training_seeds"]} for v, a in acc.items()}


def main_cell(config: Config, out_dir: str) -> dict:
    """The main full model (data seed ``config.seed``, all demonstrations) and the sections that use it."""
    import matplotlib

    matplotlib.use("Agg")
    import torch

    from skillweave.specify.model import SpecificationModel

    torch.set_num_threads(1)
    out, durations, results = Path(out_dir), {}, {}
    rng = np.random.default_rng(config.seed)
    t0 = time.perf_counter()
    train, test = tabletop_data(config.seed, config)
    model = SpecificationModel(model_config(config.seed, "full", config)).fit(train.all())
    model.save(out / "model_full")
    durations["main_model"] = time.perf_counter() - t0
    for name, fn in (("latent", lambda: latent_section(model, test, out, rng)),
                     ("interpolation", lambda: interpolation_section(model, test, config.interp_weights,
                                                                     config.interp_scenes, out, rng)),
                     ("editing", lambda: editing_section(model, test, config.edit_starts, config.edit_steps, out,
                                                         rng))):
        t0 = time.perf_counter()
        results[name] = fn()
        durations[name] = time.perf_counter() - t0
    # the causal queries ask what the data imply, so they run on the mean of several fits: one fit's
    # idiosyncratic reaction to an item is not a property of the specification
    t0 = time.perf_counter()
    surrogate = fit_surrogate(train.all(), config, first=model)
    durations["causal_fits"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    rng_again = twin_rng(rng)
    results["causal"] = causal_table(surrogate, test, config, out, rng)
    durations["causal"] = time.perf_counter() - t0
    # the analysis again after the users labelled isolating queries (specify.queries): in random
    # demonstrations a harmless item can co-occur with one that matters, and the surrogate learns that
    t0 = time.perf_counter()
    data, asked = answer_queries(train, config)
    results["causal"]["after_queries"] = {
        **causal_table(fit_surrogate(data, config), test, config, out, rng_again, "table4_causal_after_queries",
                       "Table 4 after isolating queries"),
        "queries": asked,
    }
    durations["causal_after_queries"] = time.perf_counter() - t0
    return {"results": results, "durations": durations}


def rules_cell(config: Config, out_dir: str) -> dict:
    """Table 5 / Fig 31 (CP-SAT) with its own random stream (seed ``config.seed`` + 1)."""
    import matplotlib

    matplotlib.use("Agg")
    t0 = time.perf_counter()
    rules = rules_section(config.rules_examples, Path(out_dir), np.random.default_rng(config.seed + 1))
    return {"rules": rules, "seconds": time.perf_counter() - t0}


def _cell(kind: str, **kwargs) -> dict:
    """One unit of the sweep: a Fig 28 cell, the main-model sections or the CP-SAT sections."""
    return {"accuracy": accuracy_cell, "main": main_cell, "rules": rules_cell}[kind](**kwargs)


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict:
    """Every section; all of them are cells of one process pool (the main model and CP-SAT beside Fig 28)."""
    import matplotlib

    matplotlib.use("Agg")

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    durations: dict[str, float] = {}

    t0 = time.perf_counter()
    split = seed_split(config)
    data_seeds = split.roles["fig28"]
    cells = [{"kind": "main", "config": config, "out_dir": str(out_dir)},
             {"kind": "rules", "config": config, "out_dir": str(out_dir)}]
    # a data seed's network cells next to each other, so a worker often reuses the seed's data (made once per
    # process); the seconds-long IRL cells last, so they fill the pool's tail instead of a network fit
    groups = ([v for v in config.variants if v != "irl"], [v for v in config.variants if v == "irl"])
    cells += [{"kind": "accuracy", "seed": s, "variant": v, "cfg": config}
              for group in groups for s in data_seeds for v in group]
    main, rules, *cell_out = run_cells(_cell, cells, backend, desc="specifications")
    durations["all_cells_wall"] = time.perf_counter() - t0
    acc: dict = {}
    for v in config.variants:
        a = np.array([c["accuracy"] for c in cell_out if c["variant"] == v])
        # quartiles over the data randomisations, each with its own training data and model fit
        acc[v] = {"mean": a.mean(0).tolist(), **quartiles(a), "per_seed": a.tolist(), "n_training_seeds": len(a)}
    _fig28(acc, config, out_dir)
    durations["accuracy_cells_cpu"] = float(sum(c["seconds"] for c in cell_out))
    durations.update(main["durations"])
    durations["rules"] = rules["seconds"]
    results: dict = {"accuracy": acc, **main["results"]}
    rules = rules["rules"]
    results["rules"] = {k: v for k, v in rules.items() if not k.startswith("_")}
    results["planning"] = rules["_plan"]
    results["cp_sat_times"] = rules["_cp_sat"]

    results["targets"] = {
        "full_at_1_ge_0.72": acc["full"]["mean"][0] >= 0.72 if "full" in acc and config.per_scene[0] == 1 else None,
        "full_at_9_ge_0.99": acc["full"]["mean"][-1] >= 0.99 if "full" in acc and config.per_scene[-1] == 9 else None,
        "full_above_irl": bool(np.mean(acc["full"]["mean"]) > np.mean(acc["irl"]["mean"]))
        if "full" in acc and "irl" in acc else None,
        "editing": {t: (results["editing"][t] or 0) >= g for t, g in
                    (("careful", 0.75), ("normal", 0.95), ("aggressive", 1.0))},
        "causal_recovered": results["causal"]["recovered"],
        "causal_recovered_after_queries": results["causal"]["after_queries"]["recovered"],
        "thresholds_inside": all(r[n]["inside"] for r in results["rules"].values() for n in ("T_min", "R_1", "R_2")),
        "envelopes_narrow": all(r["narrows"] for r in results["rules"].values()),
    }
    results["accuracy"] = _on_counts_1_to_9(acc, config.per_scene)
    # Fig 28: one training seed per randomisation; every other section: the main model's one data seed
    # (Table 4's surrogate: causal_fits model seeds on it)
    results["n_training_seeds"] = {"accuracy": config.seeds, "latent": 1, "interpolation": 1, "editing": 1,
                                   "causal": 1, "causal_model_fits": config.causal_fits}
    write_results(out_dir, "specifications", results, config=config, seeds=split.to_json(),
                  durations=durations)
    return results
