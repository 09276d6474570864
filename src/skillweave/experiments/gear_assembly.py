"""§3.5.2 gear assembly: Tables 1-2, Fig 20 — MP, DMP and CNN skills on a MuJoCo Panda, composed by Eq. 10.

The models are trained by :func:`skillweave.tasks.gear.training.train_models` per training seed (cached under
``out_dir/models``). Evaluation on held-out seeds per training seed: composed with a 3-skill lookahead and
greedy (Eq. 10), the lookahead composer with the stall cooldown (wasted activations, issue 21), the selection
diagnostic, and (first training seed) Table 2 per method, Table 1 and Fig 20. Design: start states 0-19,
5000-5007 and 6000-6019 (the earlier evaluation seeds, looked at since) with training seeds 0-2; reported:
training seeds 3-5 and start states ``eval_seed0`` + 0..trials-1, never used for a choice.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.results import SeedSplit, write_results
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.gear.training import TASKS, TrainingConfig, clock, loaded_models, model_paths, stage, world
from skillweave.tasks.gear.training import train_models as _train

NAME = "gear-assembly"
__all__ = ["NAME", "Config", "make_config", "model_paths", "run"]


@dataclass
class Config(TrainingConfig):
    """The reproduction: training (:class:`~skillweave.tasks.gear.training.TrainingConfig`) + evaluation.

    Args:
        trials: evaluation trials per cell (seeds eval_seed0 + 0..trials-1).
        train_seeds: the training seeds a run covers (Table 2's per-method rows and Table 1: the first); the
            design rounds used 0-2 (``design_train_seeds``), so the reported ones are fresh.
        stall_cooldown: decisions a skill whose activation did not raise G sits out in the progress-aware
            runs (``ComposerConfig.stall_cooldown``; sequence-planning's value, not tuned here).
        selection_trials: evaluation seeds per training seed whose decisions are probed against true futures.
    """

    trials: int = 20
    train_seeds: tuple[int, ...] = (3, 4, 5)
    eval_seed0: int = 7000
    # start states and training seeds looked at while designing
    design_seeds: tuple[int, ...] = (*range(20), *range(5000, 5008), *range(6000, 6020))
    design_train_seeds: tuple[int, ...] = (0, 1, 2)
    stall_cooldown: int = 2
    selection_trials: int = 3

    def eval_seeds(self) -> list[int]:
        return list(seed_split(self).evaluation)


def seed_split(cfg: Config) -> SeedSplit:
    """Design start states (``cfg.design_seeds``) and the held-out ones this config evaluates on."""
    return SeedSplit(tuple(cfg.design_seeds), tuple(cfg.eval_seed0 + i for i in range(cfg.trials)),
                     note="a seed is the start state (reset seed) of a trial, the same for every method and training "
                     "seed; training seeds (models, demonstrations, exploration) are listed under 'training'")


def make_config(quick: bool, seeds: int | None) -> Config:
    # --quick: one training seed, fewer trials, no Table 1 deep heads (their training alone is ~10 min)
    if quick:
        cfg = Config(trials=8, heads=("small",), train_seeds=Config.train_seeds[:1], selection_trials=2)
    else:
        cfg = Config()
    if seeds is not None:
        cfg.trials = int(seeds)
    return cfg


def _trial_cell(kind: str, method: str, task: str, seed: int, models: str, cfg: Config, insert_head: str = "small",
                record: bool = False, lookahead: int = 1, stall: bool = False) -> dict[str, Any]:
    """One evaluation trial. kind: 'subtask' | 'full' | 'composed' | 'selection' (decisions vs true futures)."""
    from skillweave.tasks.gear import metrics
    from skillweave.tasks.gear.library import make_composer, make_library

    # MP and DMP act on joints and poses only: their trials run without rendering (same physics, ~6x faster)
    env, _, _ = world(cfg, render=kind in ("composed", "selection") or method == "CNN")
    m = loaded_models(models, cfg)
    lib = make_library(m, env, insert_head, with_dynamics=kind in ("composed", "selection"))
    rng = np.random.default_rng(10_000 + seed)
    t0, c0 = time.perf_counter(), time.process_time()
    out: dict[str, Any] = {"kind": kind, "method": method, "task": task, "seed": seed, "insert_head": insert_head,
                           "train_seed": cfg.train_seed, "lookahead": lookahead, "stall": stall}
    ccfg = dataclasses.replace(cfg.composer, lookahead=lookahead, stall_cooldown=cfg.stall_cooldown if stall else None)
    if kind == "subtask":
        out.update(metrics.subtask_trial(env, lib, method, task, seed, rng))
    elif kind == "full":
        out.update(metrics.full_trial(env, lib, method, seed, rng))
    elif kind == "composed":
        out.update(metrics.composed_trial(make_composer(lib, m, ccfg), env, seed, record=record))
    elif kind == "selection":
        from skillweave.compose.diagnostics import selection_report

        rep = selection_report(make_composer(lib, m, ccfg), env, [seed])
        out.update(success=rep.successes == 1, agreements=rep.agreements, decisions=rep.decisions,
                   per_skill={n: c.summary() for n, c in rep.per_skill.items()}, disagreements=rep.disagreements)
    out["wall_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    return out



# -- the experiment ---------------------------------------------------------------------------------------
def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    from skillweave.tasks.gear import metrics
    from skillweave.tasks.gear.figures import fig20, write_run_video
    from skillweave.tasks.gear.library import METHODS
    from skillweave.tasks.gear.models import load_models

    out_dir = Path(out_dir)
    models = out_dir / "models"
    models.mkdir(parents=True, exist_ok=True)
    log: dict[str, Any] = {"durations": {}, "cpu": {}, "per_training_seed": {}}
    t_all = clock()
    cfgs = [dataclasses.replace(config, train_seed=ts) for ts in config.train_seeds]
    for c in cfgs:
        log["per_training_seed"][c.train_seed] = sub = {"durations": {}}
        _train(c, models, backend, sub, deep_heads=c is cfgs[0])
    c0, la = cfgs[0], config.composer.lookahead

    t = clock()
    seeds = config.eval_seeds()
    cells: list[dict[str, Any]] = []
    for meth in METHODS:  # Table 2's per-method rows: the first training seed
        for task in TASKS:
            cells += [{"kind": "subtask", "method": meth, "task": task, "seed": s, "cfg": c0} for s in seeds]
        cells += [{"kind": "full", "method": meth, "task": "full", "seed": s, "cfg": c0} for s in seeds]
    comp = {"kind": "composed", "method": "composed", "task": "full"}
    for c in cfgs:  # composed, with the lookahead and greedy (Eq. 10) on the same seeds, and the diagnostic
        cells += [{**comp, "seed": s, "cfg": c, "lookahead": k, "record": c is c0 and k > 1}
                  for k in sorted({la, 1}) for s in seeds]
        cells += [{"kind": "selection", "method": "composed", "task": "full", "seed": s, "cfg": c, "lookahead": la}
                  for s in seeds[: config.selection_trials]]
    for h in config.heads[1:]:
        cells += [{"kind": "subtask", "method": "CNN", "task": "insert", "seed": s, "insert_head": h, "cfg": c0}
                  for s in seeds]
        cells += [{**comp, "seed": s, "insert_head": h, "cfg": c0, "lookahead": la} for s in seeds]
    # progress-aware selection (issue 21): the same composer with the stall cooldown (first training seed)
    cells += [{**comp, "seed": s, "cfg": c0, "lookahead": la, "stall": True} for s in seeds]
    for c in cells:
        c["models"] = str(models)
    res = run_cells(_trial_cell, cells, backend, desc="evaluation trials")
    stage(log, "evaluation", t)

    def rows(kind: str, **match: Any) -> list[dict[str, Any]]:
        return [r for r in res if r["kind"] == kind and all(r[k] == v for k, v in match.items())]

    main = [r for r in res if r["insert_head"] == "small" and r["train_seed"] == c0.train_seed and not r["stall"]]
    composed = rows("composed", insert_head="small", lookahead=la, stall=False)
    table2: dict[str, Any] = metrics.method_rows(main, METHODS)
    table2["composed"] = metrics.composed_row(composed)
    table2["composed_greedy"] = metrics.composed_row(rows("composed", insert_head="small", lookahead=1, stall=False))
    robustness: dict[str, Any] = {"training_seeds": list(config.train_seeds), "composed_full": [], "greedy_full": [],
                                  "wilson95_per_seed": [], "wilson95": table2["composed"]["wilson95"]}
    for c in cfgs:
        own = metrics.composed_row(rows("composed", insert_head="small", lookahead=la, stall=False,
                                        train_seed=c.train_seed))
        robustness["composed_full"].append(own["full"])
        robustness["wilson95_per_seed"].append(own["wilson95"])
        robustness["greedy_full"].append(metrics.success_rate(rows("composed", insert_head="small", lookahead=1,
                                                                   stall=False, train_seed=c.train_seed)))
    selection = metrics.selection_summary(rows("selection"), {c.train_seed: rows("selection", train_seed=c.train_seed)
                                                              for c in cfgs})
    table1 = {h: {"insert": metrics.success_rate(rows("subtask", insert_head=h, method="CNN", task="insert",
                                                      train_seed=c0.train_seed)),
                  "full": metrics.success_rate(rows("composed", insert_head=h, lookahead=la, stall=False,
                                                    train_seed=c0.train_seed))} for h in config.heads}
    stalls = {"with": metrics.wasted_summary(rows("composed", insert_head="small", lookahead=la, stall=True)),
              "without": metrics.wasted_summary(composed)}
    wasted = {k: v["mean"] for k, v in stalls.items()}  # wasted activations per composed run
    wasted["detail"] = {**stalls, "stall_cooldown": config.stall_cooldown, "tolerance": 1e-3,
                        "definition": "an activation after which G did not rise by more than 1e-3, or that re-selects "
                                      "the skill whose activation just before ended without success; never the "
                                      "goal-reaching one. 'with': the stall cooldown, first training seed"}
    results = {
        "table2": table2, "table1": table1, "robustness": robustness, "selection": selection,
        "wasted_activations": wasted, **metrics.sequence_summary(composed),
        "safety_violations": metrics.shield_violations(main),
        "trials": [{k: v for k, v in r.items() if not isinstance(v, np.ndarray) and k != "scores"} for r in res],
        "training": log,
        "targets": {
            "composed_full>=0.9_every_training_seed": all((v or 0) >= 0.9 for v in robustness["composed_full"]),
            "decision_agreement>=0.9": (selection["decision_agreement"] or 0) >= 0.9,
            "MP_insert<=0.3": (table2["MP"]["insert"] or 0) <= 0.3,
            "DMP_insert<=0.3": (table2["DMP"]["insert"] or 0) <= 0.3,
        },
    }
    rec = next((r for r in composed if "frames_head" in r and r["success"]), None) or next(
        (r for r in composed if "frames_head" in r), None)
    if rec is not None:
        results["fig20"] = fig20(rec, load_models(model_paths(c0, models), c0.composer.horizon, c0.heads), out_dir)
        results["video"] = write_run_video(rec, out_dir / f"{NAME}_composed.mp4")
        (out_dir / f"{NAME}-trace.json").write_text(json.dumps(rec["trace"], indent=1))
    stage(log, "total", t_all)
    write_results(out_dir, NAME, results, config=config,
                  seeds={**seed_split(config).to_json(), "design_training_seeds": list(config.design_train_seeds),
                         "training": list(config.train_seeds)},
                  durations=log["durations"], cpu_s=log["cpu"])
    return results


def export_assets(models: Path, cfg: Config, dest: Path) -> Path:
    """Copy the models one composed run needs from a run's ``models`` folder to ``dest`` with a manifest."""
    from skillweave.tasks.gear.models import export_assets as export

    return export(model_paths(cfg, Path(models)), dest)
