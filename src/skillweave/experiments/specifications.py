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

import functools
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from skillweave.core.results import SeedSplit, quartiles, rate_with_interval, seed_ranges, write_results
from skillweave.sweep import SweepBackend, run_cells

TYPES = ("careful", "normal", "aggressive")
ITEMS = ("bowl", "plate", "cutlery", "glass")
# Design seeds (issue 17): data seeds 0-2 (the main model's data set 0 and its streams 1 (CP-SAT) and 2
# (queries); editing screens on data seeds 0 and 1; Table 4's 1200 steps and the query protocol on 0) and
# 1000-1011 (Fig 28's old randomisations 1000-1009; the specification additions chosen on sets A = 1000-1005 and
# B = 1006-1011; the query protocol checked on 1000-1008; docs/specify.md). Evaluation: fresh data seeds.
DESIGN_SEEDS = seed_ranges((0, 3), (1000, 1012))
MAIN_SEED = 20_000  # the main model's data seed (Fig 29-31, Tables 3-5); streams MAIN_SEED + 1, + 2
FIG28_OFFSET = 21_000  # Fig 28's data randomisations 21000, 21001, ... (specification-links uses the same)
EXPECTED_LINKS = {
    "careful": {o: True for o in ITEMS},
    "normal": {o: o == "glass" for o in ITEMS},
    "aggressive": {o: False for o in ITEMS},
}


@dataclass
class Config:
    """Sizes of every section; ``quick`` changes only counts, never the models or the code path."""

    seeds: int = 10  # data randomisations for Fig 28
    per_scene: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8, 9)
    variants: tuple[str, ...] = ("full", "ae", "classifier", "irl")
    n_train_scenes: int = 20  # per user type
    n_test_scenes: int = 20  # per user type, novel items
    n_traj: int = 10  # demonstrations per scene
    model_steps: int = 600
    edit_steps: int = 30
    edit_starts: int = 2  # invalid initial trajectories per test scene and type
    causal_z_per_scene: int = 32
    causal_permutations: int = 5000
    causal_fits: int = 3  # Table 4's surrogate: mean prediction of this many fits of the main model (seeds differ)
    causal_steps: int = 1200  # ... each trained this many steps (the main model: model_steps); docs/specify.md round 8
    query_per_item: int = 2  # isolating queries per item type and training scene
    interp_weights: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    interp_scenes: int = 10
    rules_examples: tuple[int, ...] = (2, 5, 10, 20, 40)
    seed: int = MAIN_SEED  # the main model's data (and model) seed
    seed_offset: int = FIG28_OFFSET  # Fig 28's data randomisations: seed_offset, seed_offset + 1, ...
    design_seeds: tuple[int, ...] = DESIGN_SEEDS
    extra: dict = field(default_factory=dict)


def make_config(quick: bool, seeds: int | None) -> Config:
    # quick: 4 of the 9 counts (6 until round 8, when Table 4's longer surrogate fits needed the time); each
    # count's fit is seeded on its own, so they equal those of a 9-count quick sweep
    cfg = Config(seeds=2, per_scene=(1, 2, 5, 9), n_test_scenes=8, causal_z_per_scene=24, interp_scenes=5,
                 causal_permutations=2000, rules_examples=(2, 10, 40)) if quick else Config()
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


# --- data ---------------------------------------------------------------------------------------------------
def tabletop_data(seed: int, cfg: Config):
    """Training and novel-item test splits of data randomisation ``seed`` (§4.7.1 sizes from ``cfg``); shared,
    so read-only."""
    return _tabletop_data(seed, cfg.n_train_scenes, cfg.n_test_scenes, cfg.n_traj)


@functools.lru_cache(maxsize=12)  # a worker process runs several Fig 28 cells of one data seed (4 s each to make)
def _tabletop_data(seed: int, n_train: int, n_test: int, n_traj: int):
    from skillweave.specify.tabletop import make_split

    rng = np.random.default_rng(seed)
    return make_split(rng, n_train, n_traj, "train"), make_split(rng, n_test, n_traj, "novel")


def model_config(seed: int, variant: str, cfg: Config):
    """The reproduction's SpecificationConfig for ``variant`` ("full" | "ae" | "classifier")."""
    from skillweave.specify.model import SpecificationConfig

    # z_I dropout 0.9: with 20 scenes per type (one demonstration each at k = 1) C otherwise learns
    # scene → label from z_I; per-item colour jitter: the novel items' colours must not decide their type;
    # mirror-averaged predictions; one classifier head per user type, maps pooled also along the curves
    # 0.04 to either side of the path (what lies just beside it), and β = 0.01 (the AE and classifier
    # variants set their own α, β). Each measured in docs/specify.md (library defaults stay as they were)
    return SpecificationConfig(variant=variant, steps=cfg.model_steps, seed=seed, z_dropout=0.9,
                               item_colour_jitter=0.5, mirror_predict=True, classifier_heads="per_type",
                               path_offsets=(0.04,), beta=1e-2)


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


# --- sections on the main model -------------------------------------------------------------------------
def _latent_section(model, test, cfg: Config, out_dir: Path, rng: np.random.Generator) -> dict:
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


def _interpolation_section(model, test, cfg: Config, out_dir: Path, rng: np.random.Generator) -> dict:
    import matplotlib.pyplot as plt

    from skillweave.specify.demonstrators import z_valid

    rows = []
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(test.images[0], extent=[0, 1, 0, 1])
    colours = plt.cm.viridis(np.linspace(0, 1, len(cfg.interp_weights)))
    for w, col in zip(cfg.interp_weights, colours):
        blend = {"careful": 1 - w, "aggressive": w}
        valid_under = {t: [] for t in TYPES}
        lengths = []
        for i in range(min(cfg.interp_scenes, len(test.scenes))):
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


def _editing_section(model, test, cfg: Config, out_dir: Path, rng: np.random.Generator) -> dict:
    import matplotlib.pyplot as plt

    from skillweave.specify.demonstrators import Z_HIGH, Z_LOW, z_valid

    success: dict[str, list[bool]] = {t: [] for t in TYPES}
    examples = []
    for i, sc in enumerate(test.scenes):
        for t in TYPES:
            cand = rng.uniform(Z_LOW, Z_HIGH, size=(400, 2))
            bad = cand[~z_valid(cand, sc, t)][: cfg.edit_starts]
            if not len(bad):
                continue
            path = model.edit(test.images[i], bad, t, steps=cfg.edit_steps)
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
            path = model.edit(test.images[i], z0[None], t, steps=cfg.edit_steps)[:, 0]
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


def causal_table(model, test, cfg: Config, out_dir: Path | None, rng: np.random.Generator,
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
        _plot_table4(sym, out_dir, name, title)
    return {
        "p_valid": sym["p_valid"], "links": sym["links"], "p_values": sym["p_values"], "effect": sym["effect"],
        "effect_members": sym["effect_members"],
        "type_effects": typ, "true_p_valid": true_p, "oracle_links": oracle_links,
        "oracle_p_values": oracle_p_values, "expected_links": EXPECTED_LINKS,
        "recovered": recovered, "settings": asdict(ccfg), "seconds": time.perf_counter() - t0,
    }


def _plot_table4(sym: dict, out_dir: Path, name: str, title: str) -> None:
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


# --- rules ----------------------------------------------------------------------------------------------------
def _rules_section(cfg: Config, out_dir: Path, rng: np.random.Generator) -> dict:
    import matplotlib.pyplot as plt

    from skillweave.specify.rules import RuleFitter, cost_map, distances, is_valid, plan_path
    from skillweave.specify.workbench import AREA, DRILL_GOAL, DRILL_START, OBJECTS, PARTICIPANTS, demonstrations

    n_max = max(cfg.rules_examples)
    res: dict = {}
    times: list[float] = []
    fig, axes = plt.subplots(2, len(PARTICIPANTS), figsize=(4.5 * len(PARTICIPANTS), 7), squeeze=False)
    fitted = {}
    for c, p in enumerate(PARTICIPANTS):
        trs, v = demonstrations(p, n_max, n_max, rng)
        d = distances(trs, OBJECTS)
        iv, ii = np.flatnonzero(v), np.flatnonzero(~v)
        prog: dict = {"vary_valid": [], "vary_invalid": []}
        cache: dict = {}
        for key, counts in (("vary_valid", [(k, n_max) for k in cfg.rules_examples]),
                            ("vary_invalid", [(n_max, k) for k in cfg.rules_examples])):
            for nv, ni in counts:
                if (nv, ni) not in cache:  # the two sweeps share their last point
                    idx = np.concatenate([iv[:nv], ii[:ni]])
                    cache[nv, ni] = RuleFitter([d[i] for i in idx], v[idx], p.f_max).envelope()
                    times += cache[nv, ni].solve_times_s
                env = cache[nv, ni]
                prog[key].append({"n_valid": int(nv), "n_invalid": int(ni), "bounds": env.bounds,
                                  "lt_min": env.lt_min, "lt_max": env.lt_max})
        final = prog["vary_valid"][-1]
        truth = p.truth()
        res[p.name] = {
            name: {"min": final["bounds"][name][0], "max": final["bounds"][name][1], "true": truth[name],
                   "lt_min": final["lt_min"][name], "lt_max": final["lt_max"][name],
                   "inside": final["bounds"][name][0] <= truth[name] <= final["bounds"][name][1]}
            for name in truth
        }
        res[p.name]["f_max"] = p.f_max
        res[p.name]["progression"] = prog
        widths = [sum(b["bounds"][n][1] - b["bounds"][n][0] for n in truth) for b in prog["vary_valid"]]
        widths_i = [sum(b["bounds"][n][1] - b["bounds"][n][0] for n in truth) for b in prog["vary_invalid"]]
        res[p.name]["narrows"] = bool(widths[-1] <= widths[0] and widths_i[-1] <= widths_i[0]
                                      and widths[-1] < widths[0] + widths_i[0])
        fitted[p.name] = final
        for r, key in enumerate(("vary_valid", "vary_invalid")):
            ax = axes[r, c]
            xs = [b["n_valid" if key == "vary_valid" else "n_invalid"] for b in prog[key]]
            for name, col in zip(truth, ("k", "tab:blue", "tab:orange")):
                lo = [b["bounds"][name][0] for b in prog[key]]
                hi = [b["bounds"][name][1] for b in prog[key]]
                ax.fill_between(xs, lo, hi, color=col, alpha=0.25)
                ax.axhline(truth[name], color=col, ls="--", lw=0.8)
                ax.plot(xs, hi, color=col, label=name)
                ax.plot(xs, lo, color=col)
            ax.set_xscale("log")
            ax.set_xticks(xs, [str(x) for x in xs])
            ax.minorticks_off()
            ax.set_xlabel("valid examples" if key == "vary_valid" else "invalid examples")
            ax.set_ylabel("threshold (px)")
            ax.set_title(f"{p.name}: envelope ({n_max} {'invalid' if key == 'vary_valid' else 'valid'} fixed)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "fig31_envelopes.png", dpi=110)
    plt.close(fig)

    # cost map from participant 1's safest fitted rules, and one planned path
    p = PARTICIPANTS[0]
    b = fitted[p.name]["bounds"]
    t_min, radii = b["T_min"][1], np.array([b["R_1"][1], b["R_2"][1]])
    cmap = cost_map((AREA[1], AREA[0]), OBJECTS, t_min, radii)
    t0 = time.perf_counter()
    path = plan_path(cmap, tuple(DRILL_START.astype(int)), tuple(DRILL_GOAL.astype(int)), weight=1.0)
    plan_s = time.perf_counter() - t0
    # resample at the demonstrations' typical spacing before judging it with the true rule
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    q = np.linspace(0, s[-1], max(3, int(s[-1] / 5)))
    judged = np.stack([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])], -1)
    dj = distances([judged], OBJECTS)[0]
    plan = {"participant": p.name, "thresholds_used": {"T_min": t_min, "R": radii.tolist()},
            "length_px": float(s[-1]), "straight_px": float(np.linalg.norm(DRILL_GOAL - DRILL_START)),
            "valid_under_true_rule": {q_.name: is_valid(dj, q_.t_min, q_.radii, q_.f_max) for q_ in PARTICIPANTS},
            "plan_seconds": plan_s}
    fig, ax = plt.subplots(figsize=(6, 4.5))
    shown = np.where(np.isfinite(cmap), cmap, np.nan)
    ax.imshow(shown, origin="upper", cmap="magma_r")
    ax.imshow(np.where(np.isinf(cmap), 1.0, np.nan), origin="upper", cmap="Greys", vmin=0, vmax=1)
    ax.plot(path[:, 0], path[:, 1], "c-", lw=2)
    ax.plot(*DRILL_START, "go")
    ax.plot(*DRILL_GOAL, "r*")
    ax.set_title(f"cost map from {p.name}'s fitted rules + planned drill path")
    fig.savefig(out_dir / "fig31_costmap_path.png", dpi=110)
    plt.close(fig)
    res["_plan"] = plan
    res["_cp_sat"] = {"n_solves": len(times), "mean_s": float(np.mean(times)), "max_s": float(np.max(times)),
                      "total_s": float(np.sum(times))}
    return res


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


def fit_surrogate(data, cfg: Config, first=None):
    """Table 4's surrogate, a :class:`~skillweave.specify.causal.SurrogateEnsemble` of ``cfg.causal_fits`` fits
    of the full model on ``data`` (model seeds ``cfg.seed`` + 100 k, ``cfg.causal_steps`` steps each);
    ``first``: the k = 0 fit, if already made with those steps."""
    from skillweave.specify.causal import SurrogateEnsemble
    from skillweave.specify.model import SpecificationModel

    fits = [first] if first is not None and first.cfg.steps == cfg.causal_steps else []
    configs = [replace(model_config(cfg.seed + 100 * k, "full", cfg), steps=cfg.causal_steps)
               for k in range(len(fits), cfg.causal_fits)]
    fits += [SpecificationModel(c).fit(data) for c in configs]
    return SurrogateEnsemble(fits)


def twin_rng(rng: np.random.Generator) -> np.random.Generator:
    """A generator in ``rng``'s current state: the second Table 4 draws the same random paths as the first."""
    twin = np.random.default_rng()
    twin.bit_generator.state = rng.bit_generator.state
    return twin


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
    for name, fn in (("latent", _latent_section), ("interpolation", _interpolation_section),
                     ("editing", _editing_section)):
        t0 = time.perf_counter()
        results[name] = fn(model, test, config, out, rng)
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


def answer_queries(train, cfg: Config):
    """Isolating queries on every training scene, labelled by that scene's simulated user; the extended data."""
    from skillweave.specify.demonstrators import z_valid
    from skillweave.specify.queries import QueryConfig, isolating_queries

    qcfg = QueryConfig(per_item=cfg.query_per_item)
    q = isolating_queries(train.scenes, np.random.default_rng(cfg.seed + 2), qcfg)
    types = [train.user_type[i] for i in q.scene]
    valid = [bool(z_valid(z, train.scenes[i], t)[0]) for z, i, t in zip(q.z, q.scene, types)]
    asked = {"n": len(q), "n_demonstrations": int(sum(len(v) for v in train.valid)), "settings": asdict(qcfg),
             "valid_fraction": {t: float(np.mean([v for v, tt in zip(valid, types) if tt == t])) for t in TYPES}}
    return train.all().extend(q.scene, q.z, valid, types), asked


def rules_cell(config: Config, out_dir: str) -> dict:
    """Table 5 / Fig 31 (CP-SAT) with its own random stream (seed ``config.seed`` + 1)."""
    import matplotlib

    matplotlib.use("Agg")
    t0 = time.perf_counter()
    rules = _rules_section(config, Path(out_dir), np.random.default_rng(config.seed + 1))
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
