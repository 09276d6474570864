"""Issue 15, a discrete-state task: Eq. 10 on KeyDoor with step models vs outcome models vs retrieval.

``skillweave reproduce discrete-skills [--quick]`` writes ``discrete-skills.json`` and
``discrete-skills.png`` (a composed episode on the grid beside the model-family table), and the models
under ``models/``.

Pipeline: 5 scripted demonstrations → Goal Score Estimator (labels t/(T−1)) on progress features of the
state (distances to key, door and goal, and the discrete dims); rollout collection of the seven skills
(the demonstrated sequence with ε-random choices) → per skill, one model of each family fitted on the
*same* activations: a Gaussian step model, an MDN step model (both rolled ``horizon`` steps), a
mixed-state outcome model and retrieval of recorded activations → greedy Eq. 10 composition on held-out
layouts, each decision compared with the choice under true futures (the environment cloned by
``copy.deepcopy``); beside it, the outcome models with a two-skill lookahead (``lookahead = 2``,
initiation sets learned from the collection). Design and evaluation seeds: :func:`seed_split`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.diagnostics import selection_report
from skillweave.core.results import SeedSplit, wilson_interval, write_results
from skillweave.dynamics import DynamicsTrainConfig, MLPDynamics
from skillweave.dynamics.activations import save_activation_log
from skillweave.dynamics.initiation import InitiationData, InitiationModel
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.envs.recording import FrameRecorder
from skillweave.scoring import GoalScoreEstimator, GSEConfig
from skillweave.scoring.inspect import gse_metrics
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.keydoor import SKILL_NAMES, STATE_KEY, KeyDoorEnv, make_library
from skillweave.tasks.keydoor.encoder import STATE_SPEC, make_encoder, make_scorer
from skillweave.tasks.keydoor.env import STATE_DIM
from skillweave.tasks.keydoor.learn import gse_episode, learn_data
from skillweave.tasks.keydoor.metrics import plot, summarise

NAME = "discrete-skills"
FAMILIES = ("step", "step_mdn", "outcome", "retrieval")
MODEL_KINDS = {"step": MLPDynamics, "step_mdn": MLPDynamics, "outcome": MLPOutcomeModel, "retrieval": RetrievalModel}
HEADLINE = "outcome"  # the family behind ``composed`` and ``selection``
# layouts looked at while designing the task, the state and the estimator's columns (never evaluated on)
DESIGN_CHECK_SEEDS = (*range(5000, 5100), *range(10_000, 10_050))


@dataclass(frozen=True)
class Config:
    """Settings of the discrete-skills reproduction (defaults: the full run)."""
    n_train_demos: int = 5
    n_heldout_demos: int = 10  # GSE diagnostics only
    demo_detour: float = 0.1
    collect_episodes: int = 200
    epsilon: float = 0.3
    collect_max_activations: int = 10
    eval_seeds: int = 50
    eval_seed0: int = 100_000
    seeds_per_cell: int = 25
    design_seeds: tuple[int, ...] = DESIGN_CHECK_SEEDS
    gse: GSEConfig = field(
        default_factory=lambda: GSEConfig(feature_keys=(STATE_KEY,), epochs=200, input_noise=0.3)
    )
    step: DynamicsTrainConfig = field(default_factory=lambda: DynamicsTrainConfig(epochs=100))
    step_hidden: int = 64
    step_mdn_mixtures: int = 5
    # batch 32 at lr 3e-3: the one-step skills have < 100 activations, and at the default batch 128 their
    # binary dims stayed uncertain (drop_key's end had the door open in 5 % of samples)
    outcome: OutcomeConfig = field(default_factory=lambda: OutcomeConfig(batch_size=32, lr=3e-3))
    retrieval_k: int = 5
    composer: ComposerConfig = field(
        # stall_cooldown: a skill that did not raise G sits out 2 decisions, which breaks the
        # door <-> corner loop where the estimator ranks "at the door without the key" above "at the key"
        default_factory=lambda: ComposerConfig(horizon=10, n_samples=16, max_activations=20,
                                               max_steps_per_activation=100, no_applicable="stop",
                                               stall_cooldown=2)
    )
    families: tuple[str, ...] = FAMILIES
    lookahead_families: tuple[str, ...] = ("outcome",)  # also evaluated with lookahead 2 (rows "<family>+L2")
    torch_threads: int = 1
    data_seed: int = 0
    quick: bool = False


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    """Full run: 50 held-out layouts; ``quick``: 20 and a smaller collection (same code path)."""
    cfg = Config()
    if quick:
        cfg = replace(cfg, eval_seeds=20, collect_episodes=80, seeds_per_cell=20, quick=True)
    if seeds is not None:
        cfg = replace(cfg, eval_seeds=seeds)
    return cfg


def design_seeds(cfg: Config) -> dict[str, list[int]]:
    """Every layout seed that informs a model or a design choice (disjoint from the evaluation seeds)."""
    return {
        "train_demos": list(range(cfg.n_train_demos)),
        "heldout_demos": list(range(1000, 1000 + cfg.n_heldout_demos)),
        "collection": list(range(2000, 2000 + cfg.collect_episodes)),
        "design_checks": list(cfg.design_seeds),
    }


def seed_split(cfg: Config) -> SeedSplit:
    return SeedSplit(tuple(s for v in design_seeds(cfg).values() for s in v),
                     tuple(range(cfg.eval_seed0, cfg.eval_seed0 + cfg.eval_seeds)), note="KeyDoor layout seeds")


# -- models ----------------------------------------------------------------------------------------------
def fit_family(family: str, acts: Any, cfg: Config) -> Any:
    """One skill's model of ``family`` fitted on its activations."""
    h = cfg.composer.horizon
    if family in ("step", "step_mdn"):
        k = 1 if family == "step" else cfg.step_mdn_mixtures
        m = MLPDynamics(STATE_DIM, cfg.step_hidden, n_mixtures=k, seed=cfg.data_seed)
        # paths padded to the horizon: after its end the skill leaves the world where it is
        m.fit(*acts.transitions(pad_to=h), replace(cfg.step, seed=cfg.data_seed))
        return m
    if family == "outcome":
        m = MLPOutcomeModel(STATE_SPEC, replace(cfg.outcome, seed=cfg.data_seed))
        m.fit(acts)
        return m
    if family == "retrieval":
        return RetrievalModel(acts, h, cfg.retrieval_k, STATE_SPEC)
    raise ValueError(f"unknown model family {family!r}; known: {FAMILIES}")


def train(cfg: Config, models: Path, log: dict[str, Any]) -> dict[str, Any]:
    """Demonstrations → GSE; collection → every family's per-skill models, saved under ``models``."""
    seeds = design_seeds(cfg)
    t0 = time.perf_counter()
    data = learn_data(seeds["train_demos"], seeds["collection"], heldout_seeds=seeds["heldout_demos"],
                      detour=cfg.demo_detour, gse=replace(cfg.gse, seed=cfg.data_seed), epsilon=cfg.epsilon,
                      max_activations=cfg.collect_max_activations,
                      max_steps_per_activation=cfg.composer.max_steps_per_activation, seed=cfg.data_seed)
    data.gse.save(models / "gse")
    save_activation_log(data.activations, models / "activations")
    log["learn_s"] = time.perf_counter() - t0
    for family in cfg.families:
        t0 = time.perf_counter()
        for name in SKILL_NAMES:
            fit_family(family, data.activations[name], cfg).save(models / family / name)
        log[f"fit_{family}_s"] = time.perf_counter() - t0
    return {
        "initiation": data.initiation,
        "gse": gse_metrics(data.gse, [gse_episode(e) for e in data.heldout]),
        "activations": {n: {"n": len(a), "mean_steps": float(a.durations.mean()),
                            "failure_rate": a.failure_rate()} for n, a in data.activations.items()},
    }


# -- evaluation ------------------------------------------------------------------------------------------
def composer_for(models: Path, family: str, env: KeyDoorEnv | FrameRecorder, cfg: Config,
                 initiation: InitiationData | None = None) -> Composer:
    """The composer over the library with one family's saved models, acting in ``env``: greedy Eq. 10, or
    a two-skill lookahead with initiation sets learned from ``initiation`` when that is given."""
    gse = GoalScoreEstimator.load(models / "gse")
    dyn = {n: MODEL_KINDS[family].load(models / family / n) for n in SKILL_NAMES}
    ahead = initiation is not None
    return Composer(make_library(env, dyn), make_scorer(gse), make_encoder(),
                    replace(cfg.composer, lookahead=2) if ahead else cfg.composer,
                    InitiationModel(initiation) if ahead else None)


def eval_cell(models: str, family: str, seeds: list[int], cfg: Config,
              initiation: InitiationData | None = None) -> dict[str, Any]:
    """Composed episodes of one family on ``seeds`` and their selection diagnostic (true futures as deep
    as the composer looks)."""
    torch.set_num_threads(cfg.torch_threads)
    env = FrameRecorder(KeyDoorEnv())
    comp = composer_for(Path(models), family, env, cfg, initiation)
    traces, cells = [], []
    for s in seeds:
        traces.append(comp.run(env, seed=s))
        cells.append([env.unwrapped.cell_of(f[STATE_KEY]) for f in env.frames])  # the agent's path
    rep = selection_report(comp, env, seeds)  # the same env: the skills path-find on its layout
    return {"traces": traces, "cells": cells, "decisions": rep.decisions, "agreements": rep.agreements,
            "report": rep.to_dict()}


def _family_table(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out = summarise([t for r in rows for t in r["traces"]])
    dec, agr = sum(r["decisions"] for r in rows), sum(r["agreements"] for r in rows)
    out["decision_agreement"] = agr / dec if dec else None
    out["decisions"] = dec
    out["agreement_wilson95"] = list(wilson_interval(agr, dec))
    per: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        for n, c in r["report"]["per_skill"].items():
            for k, v in c.items():
                if v is not None:  # probe-weighted means over the cells (the probe count itself summed)
                    per.setdefault(n, {}).setdefault(k, []).extend([v] if k == "probes" else [v] * c["probes"])
    out["per_skill"] = {n: {k: float(np.sum(v) if k == "probes" else np.mean(v)) for k, v in d.items()}
                        for n, d in per.items()}
    out["disagreements"] = [d for r in rows for d in r["report"]["disagreements"]][:10]
    return out


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    """Train every model, evaluate each family on the held-out layouts, write the JSON and the figure."""
    cfg = config
    out_dir = Path(out_dir)
    models = out_dir / "models"
    torch.set_num_threads(cfg.torch_threads)
    t_all = time.perf_counter()
    durations: dict[str, Any] = {}
    ev = train(cfg, models, durations)

    t0 = time.perf_counter()
    seeds = list(seed_split(cfg).evaluation)
    chunks = [seeds[i : i + cfg.seeds_per_cell] for i in range(0, len(seeds), cfg.seeds_per_cell)]
    rows = [(f, f, None) for f in cfg.families]
    rows += [(f"{f}+L2", f, ev["initiation"]) for f in cfg.lookahead_families if f in cfg.families]
    cells = [{"models": str(models), "family": f, "seeds": c, "cfg": cfg, "initiation": init}
             for _, f, init in rows for c in chunks]
    res = run_cells(eval_cell, cells, backend, desc=NAME)
    by_family: dict[str, list[dict[str, Any]]] = {row: [] for row, _, _ in rows}
    for i, r in enumerate(res):
        by_family[rows[i // len(chunks)][0]].append(r)
    table = {f: _family_table(r) for f, r in by_family.items()}
    durations["eval_s"] = time.perf_counter() - t0
    headline = HEADLINE if HEADLINE in table else cfg.families[0]
    head = table[headline]
    first = by_family[headline][0]
    plot(first["traces"][0], first["cells"][0], table, out_dir / f"{NAME}.png", headline)
    first["traces"][0].to_json(out_dir / f"{NAME}-trace.json")
    durations["total_s"] = time.perf_counter() - t_all

    results = {
        "n_train_demos": cfg.n_train_demos,
        "headline_family": headline,
        "composed": {k: head[k] for k in ("success_rate", "wilson95", "n_seeds", "mean_activations",
                                          "mean_env_steps", "distractor_activations", "sequences")},
        "selection": {k: head[k] for k in ("decision_agreement", "decisions", "agreement_wilson95", "per_skill",
                                           "disagreements")},
        "models": {f: {k: v for k, v in t.items() if k not in ("per_skill", "disagreements")}
                   for f, t in table.items()},
        "gse": ev["gse"],
        "activations": ev["activations"],
        "seeds": {**seed_split(cfg).to_json(), "design_by_use": design_seeds(cfg)},
        "targets": {
            "composed_ge_0.98": head["success_rate"] >= 0.98 and cfg.eval_seeds >= 50,
            "decision_agreement_ge_0.95": (head["decision_agreement"] or 0.0) >= 0.95,
        },
    }
    write_results(out_dir, NAME, results, config=dataclasses.asdict(cfg), durations=durations,
                  backend=backend.kind)
    _print_table(results)
    return results


def _print_table(r: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"discrete skills (KeyDoor), {r['n_train_demos']} demonstrations")
    for c in ("model family", "composed success", "Wilson 95%", "decision agreement", "activations"):
        t.add_column(c, justify="right")
    for f, m in r["models"].items():
        lo, hi = m["wilson95"]
        t.add_row(f, f"{m['success_rate']:.2f}", f"[{lo:.2f}, {hi:.2f}]", f"{m['decision_agreement']:.3f}",
                  f"{m['mean_activations'] or 0:.2f}")
    Console().print(t)
