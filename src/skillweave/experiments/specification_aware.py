"""Issue 21 part 2: composition that obeys a user's specification (ch. 4 inside ch. 3).

``skillweave reproduce specification-aware [--quick]`` learns, on design seeds, a GSE from 5 demonstrations of
the tabletop pick-and-place, one retrieval outcome model per skill from ``collect_activations`` and, per user
type (careful / normal / aggressive), a small specification model on that type's simulated labels. On held-out
scene seeds it composes without the specification (Eq. 10 on the GSE) and with it: every route is wrapped in a
:class:`~skillweave.skills.SpecificationGuard` (its retrieved path must be valid with p ≥ ``guard_threshold``)
and the goal score is a weighted mean of the GSE and a :class:`~skillweave.scoring.SpecificationTerm` on the
path summary (the carried path's farthest point from the chord, decoded by ``apex_path`` into the
single-bend curve through it), so the most valid admissible route wins. Ablations: the guard alone, the term
alone, and ``with_spec_margin`` (both, judging every path and two copies bowed ± ``spec_margin`` sideways, the
least validity counting). ``with_rules`` adds the type's CP-SAT rule envelope (Eq. 14, per-item-type
thresholds fitted on the same labels, :func:`~skillweave.specify.rules.fit_scene_rules`) as a hard initiation
constraint on every route's predicted paths. A violation is an executed (carried) path that the user type's true
rule (:mod:`skillweave.specify.demonstrators`) rejects.
Writes ``specification-aware.json`` and ``specification-aware.png``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.core.results import SeedSplit, wilson_interval, write_results
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.scoring.adapters import ViewEnsembleScorer
from skillweave.scoring.combine import SpecificationTerm
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.skills.guard import SpecificationGuard
from skillweave.specify.demonstrators import USER_TYPES, is_valid
from skillweave.specify.model import SpecificationConfig, SpecificationModel
from skillweave.specify.rules import InfeasibleRulesError, RuleConfig, RuleValidity, fit_scene_rules
from skillweave.specify.tabletop import make_split
from skillweave.specify.validity import PathValidity
from skillweave.sweep import SweepBackend
from skillweave.tasks.tabletop import GSE_DIMS, ROUTES, TabletopEnv, apex_path, demonstrate, make_library, sequences

NAME = "specification-aware"
MODES = ("without_spec", "with_spec", "guard_only", "term_only", "with_spec_margin", "with_rules")


class _Identity:
    dim = 6

    def encode(self, observation: Any) -> np.ndarray:
        return np.asarray(observation, np.float64).reshape(-1)


@dataclass(frozen=True)
class Config:
    """Settings (defaults: the full run)."""

    n_demos: int = 5
    n_collect: int = 60
    collect_epsilon: float = 0.6
    n_phases: int = 12
    gse_epochs: int = 200
    spec_scenes: int = 40  # training scenes per user type
    spec_traj: int = 16  # labelled demonstrations per scene
    spec_steps: int = 300
    guard_threshold: float = 0.5
    term_weight: float = 1.0
    guard_samples: int = 4
    n_samples: int = 4
    spec_margin: float = 0.03  # with_spec_margin: judge paths bowed by ± this too (= the demonstrators' band)
    rule_point: str = "mid"  # RuleValidity: the middle of every threshold's envelope (see docs)
    rule_scenes: int | None = None  # training scenes the rule envelope is fitted on (None: all spec_scenes)
    rule_f_max: int = 1  # Eq. 14's attention buffer F_max (given): no point may enter a region
    rule_work_limit: float = 60.0  # CP-SAT deterministic work units per solve (a guard, never reached)
    eval_seeds: int = 300
    seed: int = 0
    quick: bool = False

    @property
    def design_seeds(self) -> tuple[int, ...]:
        return tuple(s for v in design_seeds(self).values() for s in v)


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    cfg = Config()
    if quick:
        cfg = replace(cfg, eval_seeds=30, n_collect=30, spec_scenes=30, spec_steps=150, gse_epochs=100, quick=True)
    if seeds is not None:
        cfg = replace(cfg, eval_seeds=seeds)
    return cfg


def design_seeds(cfg: Config) -> dict[str, list[int]]:
    """Demonstrations, rollout collection (env reset seeds) and the specification data (one generator seed
    per user type, drawing that type's training scenes); all disjoint from evaluation."""
    return {"demonstrations": list(range(cfg.seed, cfg.seed + cfg.n_demos)),
            "collection": list(range(cfg.seed + 100, cfg.seed + 100 + cfg.n_collect)),
            "specification_data": [cfg.seed + 1000 + i for i in range(len(USER_TYPES))],
            "design_checks": list(range(5000, 5060))}  # scenes rule_point was chosen on


def evaluation_seeds(cfg: Config) -> list[int]:
    return list(range(cfg.seed + 10_000, cfg.seed + 10_000 + cfg.eval_seeds))


def seed_split(cfg: Config) -> SeedSplit:
    return SeedSplit(cfg.design_seeds, tuple(evaluation_seeds(cfg)),
                     note="tabletop env reset seeds (each draws a scene); specification_data seeds draw the "
                          "training scenes of one user type")


def learn_models(cfg: Config) -> dict[str, Any]:
    """GSE, per-skill retrieval models, and one specification model per user type."""
    torch.set_num_threads(1)
    lib = make_library()
    seeds = design_seeds(cfg)
    gse = GoalScoreEstimator(GSEConfig.for_vectors(vector_hidden=(64, 64), feature_dim=32, n_mixtures=5,
                                                   epochs=cfg.gse_epochs, seed=cfg.seed))
    gse.fit(demonstrate(seeds["demonstrations"], lib))
    log, _ = collect_activations(TabletopEnv(), lib, _Identity(), seeds["collection"],
                                 ExplorationSchedule(epsilon=cfg.collect_epsilon, max_activations=4,
                                                     sequences=tuple(sequences(len(ROUTES)))),
                                 max_steps_per_activation=80)
    outcome = {n: RetrievalModel(a, n_phases=cfg.n_phases, k=3) for n, a in log.items()}
    spec, rules = {}, {}
    for t, s in zip(USER_TYPES, seeds["specification_data"]):
        split = make_split(np.random.default_rng(s), cfg.spec_scenes, cfg.spec_traj, "train", (t,))
        spec[t] = SpecificationModel(SpecificationConfig(user_types=(t,), steps=cfg.spec_steps,
                                                         seed=cfg.seed)).fit(split.all())
        used = split.trajectories[: cfg.rule_scenes]
        trs = [tr for ts in used for tr in ts]
        scenes = [split.scenes[i] for i, ts in enumerate(used) for _ in ts]
        try:
            rules[t] = fit_scene_rules(trs, scenes, np.concatenate(split.valid[: cfg.rule_scenes]), cfg.rule_f_max,
                                       RuleConfig(work_limit=cfg.rule_work_limit))
        except InfeasibleRulesError as e:  # Eq. 14 cannot express this type's rule: no hard constraint
            rules[t] = {"infeasible": True, "conflicting_examples": len(e.conflict), "examples": len(trs)}
    return {"gse": gse, "outcome": outcome, "spec": spec, "rules": rules,
            "activations": {n: len(a) for n, a in log.items()}}


def make_composer(models: dict[str, Any], cfg: Config, user_type: str | None = None, guard: bool = True,
                  term: bool = True, margin: float = 0.0, rules: bool = False) -> tuple[Composer, list[Any]]:
    """The composer of one mode, and the validity adapters whose scene must be set per episode; ``rules``:
    the type's rule envelope (where it has one) guards every route as a hard constraint."""
    lib = make_library()
    for s in lib:
        s.dynamics = models["outcome"][s.name]
    enc = _Identity()
    blank = np.zeros((100, 100, 3), np.uint8)
    members: list[tuple[Any, Any]] = [(models["gse"], slice(0, GSE_DIMS))]
    weights, adapters = [1.0], []
    if user_type is not None and guard:
        pv = PathValidity(models["spec"][user_type], blank, user_type, dims=(0, 1), margin=margin)
        adapters.append(pv)
        lib = [SpecificationGuard(s, pv, enc, cfg.guard_threshold, cfg.n_phases, cfg.guard_samples, cfg.seed)
               if s.name in ROUTES else s for s in lib]
    envelope = models["rules"].get(user_type)
    if rules and envelope is not None and not isinstance(envelope, dict):
        rv = RuleValidity(envelope, cfg.rule_f_max, cfg.rule_point)
        adapters.append(rv)
        lib = [SpecificationGuard(s, rv, enc, 1.0, cfg.n_phases, cfg.guard_samples, cfg.seed)
               if s.name in ROUTES else s for s in lib]
    if user_type is not None and term:
        pv = PathValidity(models["spec"][user_type], blank, user_type,
                          table_xy=lambda x: apex_path(x).reshape(len(x), -1, 2), margin=margin)
        adapters.append(pv)
        members.append((SpecificationTerm(pv), slice(None)))
        weights.append(cfg.term_weight)
    cc = ComposerConfig(horizon=cfg.n_phases, n_samples=cfg.n_samples, max_activations=6,
                        max_steps_per_activation=80, no_applicable="stop")
    return Composer(lib, ViewEnsembleScorer(members, weights), enc, cc), adapters


def run_episodes(composer: Composer, adapters: list[Any], seeds: list[int]) -> list[dict[str, Any]]:
    """One composed episode per seed: success, the carried path and the chosen route."""
    out = []
    for s in seeds:
        env = TabletopEnv()
        env.reset(seed=s)
        for a in adapters:  # the specification model sees the camera image, the rules the detected items
            a.set_scene(env.scene if isinstance(a, RuleValidity) else env.image())
        tr = composer.run(env, seed=s)
        route = next((d.chosen for d in tr.decisions if d.chosen in ROUTES), None)
        out.append({"success": bool(tr.success), "path": env.carried_path(), "scene": env.scene, "route": route,
                    "stop": tr.stop_reason})
    return out


def summarise(eps: list[dict[str, Any]], user_type: str) -> dict[str, Any]:
    n = len(eps)
    ok = sum(e["success"] for e in eps)
    bad = sum(len(e["path"]) >= 3 and not bool(is_valid([e["path"]], e["scene"], user_type)[0]) for e in eps)
    routes = {r: sum(e["route"] == r for e in eps) for r in [*ROUTES, None]}
    return {"success_rate": ok / n, "violation_rate": bad / n, "successes": ok, "violations": bad, "n": n,
            "success_wilson_95": list(wilson_interval(ok, n)), "violation_wilson_95": list(wilson_interval(bad, n)),
            "routes": {str(k): v for k, v in routes.items() if v},
            "no_admissible_route": sum(e["stop"] == "no applicable skill" for e in eps)}


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg, t0 = config, time.perf_counter()
    models = learn_models(cfg)
    durations = {"learn": time.perf_counter() - t0}
    ev = evaluation_seeds(cfg)
    base = run_episodes(*make_composer(models, cfg), ev)  # one unconstrained run, judged by every type
    results: dict[str, Any] = {}
    for t in USER_TYPES:
        results[t] = {"without_spec": summarise(base, t)}
        for mode, g, w, m, r in (("with_spec", True, True, 0.0, False), ("guard_only", True, False, 0.0, False),
                                 ("term_only", False, True, 0.0, False),
                                 ("with_spec_margin", True, True, cfg.spec_margin, False),
                                 ("with_rules", True, True, 0.0, True)):
            results[t][mode] = summarise(run_episodes(*make_composer(models, cfg, t, g, w, m, r), ev), t)
        results[t]["with_rules"]["hard_constraint"] = not isinstance(models["rules"][t], dict)
    durations["evaluate"] = time.perf_counter() - t0 - durations["learn"]
    targets = {t: {"violations_le_0.05": results[t]["with_spec"]["violation_rate"] <= 0.05,
                   "success_within_0.05": results[t]["with_spec"]["success_rate"]
                   >= results[t]["without_spec"]["success_rate"] - 0.05} for t in USER_TYPES}
    doc = {"task": "tabletop pick-and-place (tasks/tabletop): pick, 5 routes (direct, via_left/right, "
                   "careful_left/right), place; the scene's items are not obstacles, the user's rule judges the way",
           **results, "targets": targets,
           "with_spec_means": f"SpecificationGuard on every route (threshold {cfg.guard_threshold}) + "
                              f"SpecificationTerm (weight {cfg.term_weight}) beside the GSE",
           "with_spec_margin_means": f"with_spec, paths also judged bowed by ±{cfg.spec_margin} (least validity)",
           "with_rules_means": f"with_spec + the type's CP-SAT envelope of Eq. 14 (per-item-type thresholds, "
                               f"F_max {cfg.rule_f_max}, thresholds at the envelope's {cfg.rule_point}) as a hard "
                               "guard: every predicted path of a route must satisfy it",
           "rule_envelopes": {t: e if isinstance(e, dict) else {"bounds": e.bounds, "solve_s": sum(e.solve_times_s)}
                              for t, e in models["rules"].items()},
           "seeds": {**seed_split(cfg).to_json(), "design_by_use": design_seeds(cfg)},
           "training": {"activations_per_skill": models["activations"],
                        "specification_models": {t: m.history[-1] for t, m in models["spec"].items()}}}
    durations["total"] = time.perf_counter() - t0
    write_results(out_dir, NAME, doc, config=cfg, durations=durations, backend=backend.kind)
    _plot(doc, out_dir / f"{NAME}.png")
    _print(doc)
    return doc


def _plot(r: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(USER_TYPES))
    for ax, key, title in ((axes[0], "success_rate", "task success"), (axes[1], "violation_rate",
                                                                       "specification violations")):
        for j, (mode, col) in enumerate((("without_spec", "tab:gray"), ("with_spec", "tab:blue"),
                                         ("with_rules", "tab:green"))):
            v = [r[t][mode][key] for t in USER_TYPES]
            ci = np.array([r[t][mode][key.split("_")[0] + "_wilson_95"] for t in USER_TYPES])
            err = np.abs(ci.T - np.array(v))
            ax.bar(x + (j - 1) * 0.27, v, 0.27, yerr=err, color=col, label=mode.replace("_", " "))
        ax.set_xticks(x, USER_TYPES)
        ax.set_ylim(0, 1.05)
        ax.set_title(f"{title} ({r['careful']['with_spec']['n']} held-out scenes, 95% Wilson)")
        if key == "violation_rate":
            ax.axhline(0.05, color="tab:red", linestyle=":", label="target 5%")
        ax.legend(fontsize=8, loc="lower center" if key == "success_rate" else "upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _print(r: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="specification-aware composition on the tabletop (held-out scenes)")
    for c in ("user type", "mode", "success", "violations", "routes"):
        t.add_column(c)
    for u in USER_TYPES:
        for m in MODES:
            v = r[u][m]
            t.add_row(u, m, f"{v['success_rate']:.2f}", f"{v['violation_rate']:.2f}",
                      " ".join(f"{k}:{n}" for k, n in v["routes"].items()))
    Console().print(t)
