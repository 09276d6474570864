"""Issue 21 part 1: lookahead over skill sequences on the detour task, where greedy Eq. 10 fails by construction.

``skillweave reproduce sequence-planning [--quick]`` learns a GSE from 5 demonstrations and one outcome model
per skill from ``collect_activations`` rollouts (design seeds), then composes on held-out evaluation seeds
with greedy Eq. 10 (with and without ``stall_cooldown``), beam search and MCTS at depths 1-4. Writes
``sequence-planning.json`` and ``sequence-planning.png`` (success per method, decision time per depth).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig
from skillweave.compose.planning import BeamPlanner, MCTSPlanner
from skillweave.core.interfaces import StateSpec
from skillweave.core.results import SeedSplit, wilson_interval, write_results
from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
from skillweave.dynamics.initiation import InitiationModel
from skillweave.dynamics.outcome import MLPOutcomeModel, OutcomeConfig
from skillweave.dynamics.retrieval import RetrievalModel
from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
from skillweave.sweep import SweepBackend
from skillweave.tasks.detour import DEMO_SEQUENCE, DetourEncoder, DetourEnv, demonstrate, make_library
from skillweave.tasks.detour.metrics import wasted_activations

NAME = "sequence-planning"


@dataclass(frozen=True)
class Config:
    """Settings (defaults: the full run)."""

    n_demos: int = 5
    n_collect: int = 150  # collection episodes (design seeds)
    collect_epsilon: float = 0.5
    model: str = "retrieval"  # outcome models: "retrieval" (nearest recorded activation) or "mlp"
    retrieval_k: int = 1
    outcome_epochs: int = 150
    gse_epochs: int = 300
    eval_seeds: int = 100
    depths: tuple[int, ...] = (1, 2, 3, 4)
    planner_depth: int = 3
    n_samples: int = 8
    max_activations: int = 15
    stall_cooldown: int = 2
    timing_repeats: int = 10
    cooldown_sweep: tuple[int, ...] = (1, 4, 8)
    exhaustive_depths: tuple[int, ...] = (2, 3)  # ComposerConfig.lookahead timed for scale
    seed: int = 0
    quick: bool = False

    @property
    def design_seeds(self) -> tuple[int, ...]:
        return tuple(s for v in design_seeds(self).values() for s in v)


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    cfg = Config()
    if quick:
        cfg = replace(cfg, eval_seeds=30, depths=(1, 2, 3), quick=True)
    if seeds is not None:
        cfg = replace(cfg, eval_seeds=seeds)
    return cfg


def design_seeds(cfg: Config) -> dict[str, list[int]]:
    """Seeds the models learn from: demonstrations and rollout collection (disjoint from evaluation)."""
    return {"demonstrations": list(range(cfg.seed, cfg.seed + cfg.n_demos)),
            "collection": list(range(cfg.seed + 100, cfg.seed + 100 + cfg.n_collect))}


def evaluation_seeds(cfg: Config) -> list[int]:
    return list(range(cfg.seed + 10_000, cfg.seed + 10_000 + cfg.eval_seeds))


def seed_split(cfg: Config) -> SeedSplit:
    return SeedSplit(cfg.design_seeds, tuple(evaluation_seeds(cfg)), note="detour start (reset) seeds")


def learn_models(cfg: Config) -> dict[str, Any]:
    """GSE from the demonstrations, an outcome model per skill and initiation sets from the collection."""
    torch.set_num_threads(1)
    lib = make_library()
    seeds = design_seeds(cfg)
    demos = demonstrate(seeds["demonstrations"], lib)
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), vector_hidden=(64, 64), feature_dim=32,
                                       n_mixtures=5, epochs=cfg.gse_epochs, input_noise=0.05, seed=cfg.seed))
    gse.fit(demos)
    log, init = collect_activations(
        DetourEnv(), lib, DetourEncoder(), seeds["collection"],
        ExplorationSchedule(epsilon=cfg.collect_epsilon, max_activations=8, sequences=(DEMO_SEQUENCE,)),
        max_steps_per_activation=20)
    models: dict[str, Any] = {}
    for n, acts in log.items():
        if cfg.model == "retrieval":
            models[n] = RetrievalModel(acts, n_phases=1, k=cfg.retrieval_k)
            continue
        m = MLPOutcomeModel(StateSpec(2), OutcomeConfig(hidden=64, ensemble=2, n_mixtures=3,
                                                        epochs=cfg.outcome_epochs, seed=cfg.seed))
        m.fit(acts)
        models[n] = m
    return {"gse": gse, "outcome": models, "initiation": InitiationModel(init, k=5),
            "activations": {n: len(a) for n, a in log.items()}}


def make_composer(models: dict[str, Any], cfg: Config, planner: Any = None, stall: bool = False,
                  lookahead: int = 1) -> Composer:
    lib = make_library()
    for s in lib:
        s.dynamics = models["outcome"][s.name]
    cc = ComposerConfig(horizon=1, n_samples=cfg.n_samples, max_activations=cfg.max_activations,
                        max_steps_per_activation=20, no_applicable="stop",
                        stall_cooldown=cfg.stall_cooldown if stall else None, lookahead=lookahead)
    return Composer(lib, models["gse"], DetourEncoder(), cc, initiation=models["initiation"], planner=planner)


def evaluate(composer: Composer, seeds: list[int], scorer: Any) -> dict[str, Any]:
    """Success, wasted activations, decision time and search size over ``seeds``."""
    ok, wasted, acts, ms, nodes = [], [], [], [], []
    for s in seeds:
        decs: list[Any] = []
        tr = composer.run(DetourEnv(), seed=s, observer=lambda d, *_, out=decs: out.append(d))
        ok.append(bool(tr.success))
        wasted.append(wasted_activations(tr, scorer))
        acts.append(tr.n_activations)
        ms += [1000.0 * d.seconds for d in decs]
        nodes += [d.plan.nodes if d.plan is not None else sum(v is not None for v in d.scores.values()) for d in decs]
    k = int(sum(ok))
    lo, hi = wilson_interval(k, len(seeds))
    return {"success_rate": k / len(seeds), "successes": k, "n": len(seeds), "wilson_95": [lo, hi],
            "wasted_activations_mean": float(np.mean(wasted)), "wasted_activations_total": int(np.sum(wasted)),
            "activations_mean": float(np.mean(acts)), "decision_ms_median": float(np.median(ms)),
            "decision_ms_p95": float(np.percentile(ms, 95)), "nodes_mean": float(np.mean(nodes)),
            "nodes_max": int(np.max(nodes))}


TIMING_STATES = ((1.0, 3.0), (1.0, 7.0), (5.0, 7.0), (9.0, 7.0), (4.1, 3.0))  # start, the detour, the pocket


def time_decisions(models: dict[str, Any], cfg: Config, planner: Any, repeats: int,
                   lookahead: int = 1) -> dict[str, float]:
    """Decision time at fixed states (start, along the detour, in the pocket), ``repeats`` each after a warm-up:
    the median and the minimum (the least disturbed by other load on a shared machine)."""
    c = make_composer(models, cfg, planner, lookahead=lookahead)
    rng = np.random.default_rng(cfg.seed)
    ms, nodes = [], []
    for st in TIMING_STATES:
        obs = np.array(st)
        c.decide(obs, rng)
        for _ in range(repeats):
            d = c.decide(obs, rng)
            ms.append(1000.0 * d.seconds)
            nodes.append(d.plan.nodes if d.plan is not None else 0)
    return {"median_ms": float(np.median(ms)), "min_ms": float(np.min(ms)), "p95_ms": float(np.percentile(ms, 95)),
            "nodes_mean": float(np.mean(nodes))}


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cfg, t0 = config, time.perf_counter()
    models = learn_models(cfg)
    durations = {"learn": time.perf_counter() - t0}
    ev = evaluation_seeds(cfg)
    gse = models["gse"]
    res: dict[str, Any] = {"greedy": evaluate(make_composer(models, cfg), ev, gse),
                           "greedy_stall_cooldown": evaluate(make_composer(models, cfg, stall=True), ev, gse)}
    per_depth: dict[str, dict[str, Any]] = {"beam": {}, "mcts": {}}
    for d in cfg.depths:
        per_depth["beam"][str(d)] = evaluate(make_composer(models, cfg, BeamPlanner(depth=d)), ev, gse)
        per_depth["mcts"][str(d)] = evaluate(make_composer(models, cfg, MCTSPlanner(depth=d)), ev, gse)
    sweep = {str(k): evaluate(make_composer(models, replace(cfg, stall_cooldown=k), stall=True), ev, gse)
             for k in cfg.cooldown_sweep}
    res["exhaustive_depth2"] = evaluate(make_composer(models, cfg, lookahead=2), ev, gse)
    res["planner_stall_cooldown"] = evaluate(make_composer(models, cfg, BeamPlanner(depth=cfg.planner_depth),
                                                           stall=True), ev, gse)
    durations["evaluate"] = time.perf_counter() - t0 - durations["learn"]
    t1 = time.perf_counter()
    timing = {k: {str(d): time_decisions(models, cfg, cls(depth=d), cfg.timing_repeats) for d in cfg.depths}
              for k, cls in (("beam", BeamPlanner), ("mcts", MCTSPlanner))}
    # the composer's exhaustive lookahead (every skill, lookahead_samples each, at every level) for scale
    timing["exhaustive"] = {str(d): time_decisions(models, cfg, None, 2, lookahead=d) for d in cfg.exhaustive_depths}
    durations["timing"] = time.perf_counter() - t1
    head = per_depth["beam"][str(cfg.planner_depth)]
    results = {
        "task": "detour (tasks/detour): 9 skills (8 compass moves + dock); a pocket on the straight line",
        "greedy": res["greedy"],
        "planner": {**head, "kind": "beam", "depth": cfg.planner_depth,
                    "decision_ms": {d: r["median_ms"] for d, r in timing["beam"].items()},
                    "decision_ms_in_episodes": {d: r["decision_ms_median"] for d, r in per_depth["beam"].items()},
                    "nodes": {d: r["nodes_mean"] for d, r in per_depth["beam"].items()},
                    "success_rate_per_depth": {d: r["success_rate"] for d, r in per_depth["beam"].items()}},
        "mcts": {**per_depth["mcts"][str(cfg.planner_depth)], "depth": cfg.planner_depth,
                 "decision_ms": {d: r["median_ms"] for d, r in timing["mcts"].items()},
                 "decision_ms_in_episodes": {d: r["decision_ms_median"] for d, r in per_depth["mcts"].items()},
                 "nodes": {d: r["nodes_mean"] for d, r in per_depth["mcts"].items()},
                 "success_rate_per_depth": {d: r["success_rate"] for d, r in per_depth["mcts"].items()}},
        "per_depth": per_depth,
        "timing": {**timing, "states": [list(t) for t in TIMING_STATES], "repeats": cfg.timing_repeats,
                   "threads": 1, "note": "wall clock of Composer.decide on a shared machine; min_ms is the least "
                                         "disturbed by other load"},
        "exhaustive_depth2": res["exhaustive_depth2"],
        "wasted_activations": {"greedy": res["greedy"]["wasted_activations_mean"],
                               "greedy_stall_cooldown": res["greedy_stall_cooldown"]["wasted_activations_mean"],
                               "planner": head["wasted_activations_mean"],
                               "planner_stall_cooldown": res["planner_stall_cooldown"]["wasted_activations_mean"],
                               "unit": "mean per episode; activations that did not raise the learned G"},
        "stall_cooldown": {"cooldown": cfg.stall_cooldown, "greedy": res["greedy_stall_cooldown"],
                           "planner": res["planner_stall_cooldown"],
                           "greedy_sweep": {k: {q: v[q] for q in ("success_rate", "wasted_activations_mean",
                                                                   "activations_mean")} for k, v in sweep.items()}},
        "seeds": {**seed_split(cfg).to_json(), "design_by_use": design_seeds(cfg)},
        "training": {"activations_per_skill": models["activations"]},
    }
    durations["total"] = time.perf_counter() - t0
    write_results(out_dir, NAME, results, config=cfg, durations=durations, backend=backend.kind)
    _plot(results, out_dir / f"{NAME}.png")
    _print(results)
    return results


def _plot(r: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    rows = [("greedy Eq. 10", r["greedy"]), ("greedy + cooldown", r["stall_cooldown"]["greedy"])]
    rows += [(f"{k} d={d}", v) for k in ("beam", "mcts") for d, v in r["per_depth"][k].items() if d != "1"]
    vals = [v["success_rate"] for _, v in rows]
    err = np.array([[v["success_rate"] - v["wilson_95"][0], v["wilson_95"][1] - v["success_rate"]] for _, v in rows]).T
    a.barh([n for n, _ in rows], vals, xerr=err, color=["tab:gray"] * 2 + ["tab:blue"] * (len(rows) - 2))
    a.set_xlim(0, 1.05)
    a.set_xlabel(f"success rate on {r['greedy']['n']} held-out seeds (95% Wilson)")
    a.set_title("detour task: success per selection rule")
    for k, c in (("beam", "tab:blue"), ("mcts", "tab:orange")):
        ds = sorted(r["timing"][k], key=int)
        b.plot([int(d) for d in ds], [r["timing"][k][d]["median_ms"] for d in ds], "o-", color=c, label=f"{k} (median)")
        b.plot([int(d) for d in ds], [r["timing"][k][d]["min_ms"] for d in ds], "--", color=c, alpha=0.5,
               label=f"{k} (min)")
    b.set_xticks([int(d) for d in ds])
    b.axhline(50, color="tab:red", linestyle=":", label="target 50 ms")
    b.set_xlabel("depth (skills)")
    b.set_ylabel("decision time [ms]")
    b.set_yscale("log")
    b.legend(fontsize=8)
    b.set_title("decision time per depth, 9 skills, one thread")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _print(r: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="sequence planning on the detour task (held-out seeds)")
    for c in ("method", "success", "95% CI", "wasted / ep", "ms / decision (fixed states)", "nodes"):
        t.add_column(c)
    rows = [("greedy", r["greedy"]), ("greedy + cooldown", r["stall_cooldown"]["greedy"])]
    rows += [(f"{k} depth {d}", v) for k in ("beam", "mcts") for d, v in r["per_depth"][k].items()]
    for n, v in rows:
        k, _, d = n.partition(" depth ")
        ms = r["timing"][k][d]["median_ms"] if d else v["decision_ms_median"]
        t.add_row(n, f"{v['success_rate']:.2f}", f"{v['wilson_95'][0]:.2f}-{v['wilson_95'][1]:.2f}",
                  f"{v['wasted_activations_mean']:.2f}", f"{ms:.1f}", f"{v['nodes_mean']:.0f}")
    Console().print(t)
