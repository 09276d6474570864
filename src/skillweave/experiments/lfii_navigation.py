"""Thesis ch. 5, structured space: LfII on 2-D navigation — Tables 8–9, salience, Fig 35–36 (and Fig 33 graph).

Each cell (demonstrator, strategy, seed) runs Algorithm 1 with the noisy expert or the simulated 8-direction
keyboard for ``n_demos`` demonstrations, then
- Table 8: success of π from uniform starts in each region k (x between target k−1 and k, y ∈ ±π/2,
  already having visited k targets), reaching target k within ``eval_horizon`` steps;
- Table 9: IoU of the best-matching node with each target disc (radius 0.2);
- graph: edges before/after pruning with the demonstrations' node sequences;
- salience (first demonstrator, first ``salience_seeds`` seeds): option 1 (avoidance search) and option 2 (Q&A);
- an MP4 per (demonstrator, strategy) of the first demonstration the robot may intervene in.
The first demonstrator's tables are at the top of ``lfii-navigation.json``, each other's under its name.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.results import SeedSplit, quartiles, rate_with_interval, seed_ranges, write_results
from skillweave.core.validation import InvalidInputError
from skillweave.envs.navigation2d import Navigation2DEnv, NavigationTask
from skillweave.interact.interventions import Strategy, fit_floor
from skillweave.interact.lfii import LfiiConfig, run_lfii, training_set
from skillweave.interact.nodes import NodeGraph, NodeSet, best_iou
from skillweave.interact.salience import RegionExpert, salience_by_avoidance, salience_by_query
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.navigation2d import MAPS, lfii_config
from skillweave.tasks.navigation2d.avoidance import GridPolicy, NavAvoidanceSimulator
from skillweave.tasks.navigation2d.evaluation import (
    DEMONSTRATORS,
    demonstration_record,
    evaluate_regions,
    make_demonstrator,
    region_kept,
)
from skillweave.tasks.navigation2d.figures import demonstration_videos, demonstrations_figure, salience_figure

NAME = "lfii-navigation"
# Design seeds (issue 17): M, e_r, gain and k were chosen on seeds 0-7 (docs/interact.md); the pre-issue-17
# reported runs (1000-1009; --quick and the keyboard runs on 1000-1003) were looked at while the method and
# its evaluation took shape. Evaluation: fresh seeds from 20000.
DESIGN_SEEDS = seed_ranges((0, 8), (1000, 1010))
EVALUATION_OFFSET = 20_000
STRATEGIES = tuple(s.value for s in Strategy)
THESIS_TABLE8 = {
    "none": [0.55, 0.20, 0.38, 0.37],
    "random_eps": [0.54, 0.27, 0.35, 0.42],
    "conditional_random": [0.38, 0.28, 0.34, 0.41],
    "conditional_lfii": [0.46, 0.64, 0.42, 0.49],
}
THESIS_TABLE9 = {
    "none": [0.45, 0.05, 0.10, 0.08],
    "random_eps": [0.53, 0.06, 0.09, 0.10],
    "conditional_random": [0.45, 0.23, 0.27, 0.21],
    "conditional_lfii": [0.55, 0.85, 0.71, 0.46],
}


@dataclass(frozen=True)
class Config:
    """Args:
    seeds: independent repetitions per strategy.
    seed_offset: first evaluation seed (fresh: never used for a choice).
    design_seeds: seeds that choices were made on (M, e_r, gain on 0–7; the old reported runs on 1000–1009).
    strategies: intervention strategies compared.
    lfii: Algorithm 1 settings (n_demos = 12 as in Tables 8–9).
    eval_starts: starts per region for Table 8.
    eval_horizon: steps allowed to reach the region's target (1.5× the expert's steps from the farthest start).
    salience_seeds: seeds (from the first) on which salience is evaluated (first demonstrator only).
    n_candidates: option 1 interventions searched per seed (thesis 1e5).
    qa_samples: option 2 samples per node.
    demonstrators: ``"expert"`` (Π: heading noise 0.1 rad, step 0.1) and/or ``"keyboard"`` (8 directions); the
        first one's tables are the headline ones.
    grid_step: resolution of the gridded policy used for the option-1 rollouts.
    rollout_horizon: steps of an option-1 rollout.
    """

    seeds: int = 10
    seed_offset: int = EVALUATION_OFFSET
    design_seeds: tuple[int, ...] = DESIGN_SEEDS
    strategies: tuple[str, ...] = STRATEGIES
    lfii: LfiiConfig = field(default_factory=lfii_config)
    eval_starts: int = 100
    eval_horizon: int = 60
    salience_seeds: int = 3
    n_candidates: int = 100_000
    qa_samples: int = 20
    demonstrators: tuple[str, ...] = DEMONSTRATORS
    grid_step: float = 0.1
    rollout_horizon: int = 250


def make_config(quick: bool, seeds: int | None) -> Config:
    """Full: 10 seeds, salience on 3. Quick: 4 seeds, salience on 1 — the same code and settings."""
    cfg = Config(seeds=4, salience_seeds=1) if quick else Config()
    cfg = replace(cfg, seeds=seeds) if seeds is not None else cfg
    seed_split(cfg)  # disjoint, or a clear error before any work
    return cfg


def seed_split(cfg: Config) -> SeedSplit:
    """Design seeds (``cfg.design_seeds``) and the evaluation seeds this config runs (checks the config)."""
    bad = [d for d in cfg.demonstrators if d not in DEMONSTRATORS] or ([] if cfg.demonstrators else ["(none)"])
    if bad:
        raise InvalidInputError(f"Config.demonstrators: {bad} not in {DEMONSTRATORS}")
    return SeedSplit(tuple(cfg.design_seeds), tuple(range(cfg.seed_offset, cfg.seed_offset + cfg.seeds)),
                     note="a seed s draws a run's initial demonstrations, expert noise and interventions (the same "
                     "for every strategy); Table 8's starts come from stream 10000 + s, salience from 20000 + s")


def run_cell(strategy: str, seed: int, seed_index: int, config: Config, demonstrator: str = "expert"
             ) -> dict[str, Any]:
    """One (demonstrator, strategy, seed): Algorithm 1, then Tables 8–9, graph pruning and (optionally) salience."""
    t0 = time.perf_counter()
    task = NavigationTask()
    maps = MAPS
    env = Navigation2DEnv(task, max_steps=config.lfii.max_steps)
    # The same seed gives the same initial demonstrations for every strategy (paired comparison).
    rng = np.random.default_rng(seed)
    lcfg = replace(config.lfii, strategy=Strategy(strategy))
    res = run_lfii(env, make_demonstrator(demonstrator, task), maps, lcfg, rng)
    t_lfii = time.perf_counter() - t0
    eval_rng = np.random.default_rng(10_000 + seed)  # same starts for every strategy
    table8 = evaluate_regions(res.policy, task, config.eval_starts, config.eval_horizon, eval_rng)
    # Secondary: starts over the whole workspace height ("all possible starting locations").
    wide = evaluate_regions(res.policy, task, config.eval_starts, config.eval_horizon, eval_rng, y_range=task.bounds[1])
    nodes: NodeSet = res.nodes
    centers, radii = nodes.centers, nodes.radii
    table9 = [best_iou(centers, radii, task.targets[k], task.radius) for k in range(task.n_targets)]
    graph = NodeGraph(len(nodes))
    edges_before = graph.n_edges
    graph.prune([nodes.assign(maps.node_state(d.observations)) for d in res.demos])
    x, y = training_set(res.demos, maps)
    out: dict[str, Any] = {
        "demonstrator": demonstrator,
        "strategy": strategy,
        "seed": seed,
        "table8": table8,
        "table9": table9,
        "table8_wide_y": wide,
        "n_nodes": len(nodes),
        "edges_before": edges_before,
        "edges_after": graph.n_edges,
        "pushed_steps": int(sum(d.intervened.sum() for d in res.demos)),
        "total_steps": int(sum(len(d) for d in res.demos)),
        "interventions": int(sum(np.sum(np.diff(d.intervened.astype(int), prepend=0) == 1) for d in res.demos)),
        "demos_succeeded": int(sum(d.success for d in res.demos)),
        "fit_floor": fit_floor(res.policy.predict(x), y),
        "seconds_lfii": t_lfii,
    }
    if seed_index < config.salience_seeds and demonstrator == config.demonstrators[0]:
        t1 = time.perf_counter()
        srng = np.random.default_rng(20_000 + seed)
        grid = GridPolicy(res.policy, task, config.grid_step)
        push_until = int(np.median([len(d) for d in res.demos[: lcfg.n_initial]]))
        sim = NavAvoidanceSimulator(grid, task, lcfg.intervention, config.rollout_horizon, push_until)
        opt1 = salience_by_avoidance(centers, radii, sim, config.n_candidates, srng)
        expert = RegionExpert(task.targets, task.radius)
        opt2 = salience_by_query(centers, radii, expert, config.qa_samples, srng)
        out["salience"] = {
            name: {
                "candidates_before": len(nodes),
                "candidates_after": int(flags.sum()),
                "true_regions_kept": int(sum(region_kept(centers, radii, flags, task))),
                "regions_kept": region_kept(centers, radii, flags, task),
                "salient": flags.tolist(),
            }
            for name, flags in (("option1", opt1.salient), ("option2", opt2))
        }
        out["salience"]["option1"]["clearance"] = opt1.clearance.tolist()
        out["salience"]["option1"]["best_rollout_success"] = opt1.success.tolist()
        out["salience"]["option2"]["questions"] = expert.n_questions
        out["seconds_salience"] = time.perf_counter() - t1
    if seed_index == 0:  # material for the figures
        out["figure"] = {
            "centers": centers.tolist(),
            "radii": radii.tolist(),
            "adjacency": np.argwhere(np.triu(graph.adjacency)).tolist(),
            "demos": [{"xy": d.observations[:, :2].tolist(), "intervened": d.intervened.tolist()} for d in res.demos],
        }
        out["video"] = demonstration_record(res.demos[lcfg.n_initial])  # the first the robot may push in
    out["seconds"] = time.perf_counter() - t0
    return out


def _aggregate(cells: list[dict[str, Any]], config: Config) -> dict[str, Any]:
    results: dict[str, Any] = {
        "table8": {},
        "table9": {},
        "table8_std": {},
        "table9_std": {},
        "table8_wide_y": {},
        "table8_wilson95": {},
        "table9_quartiles": {},
        "per_strategy": {},
        # each seed trains its own policy (and nodes) from its own demonstrations
        "n_training_seeds": len({c["seed"] for c in cells}),
    }
    for s in config.strategies:
        mine = [c for c in cells if c["strategy"] == s]
        t8 = np.array([c["table8"] for c in mine])
        t9 = np.array([c["table9"] for c in mine])
        results["table8"][s] = t8.mean(0).round(4).tolist()
        results["table9"][s] = t9.mean(0).round(4).tolist()
        results["table8_std"][s] = t8.std(0).round(4).tolist()
        results["table9_std"][s] = t9.std(0).round(4).tolist()
        results["table8_wide_y"][s] = np.mean([c["table8_wide_y"] for c in mine], axis=0).round(4).tolist()
        # Table 8 pools the region starts of every seed (eval_starts each); Table 9's IoU: quartiles over seeds
        n = config.eval_starts * len(mine)
        results["table8_wilson95"][s] = [
            rate_with_interval(float(np.round(t8[:, k] * config.eval_starts).sum()), n)["success_rate_wilson95"]
            for k in range(t8.shape[1])
        ]
        results["table9_quartiles"][s] = {k: np.round(v, 4).tolist() for k, v in quartiles(t9).items()}
        sal = [c["salience"] for c in mine if "salience" in c]
        keys = ("n_nodes", "edges_before", "edges_after", "pushed_steps", "total_steps", "interventions",
                "demos_succeeded", "fit_floor")
        per: dict[str, Any] = {key: float(np.mean([c[key] for c in mine])) for key in keys}
        if sal:
            per["salience"] = {
                opt: {
                    k: float(np.mean([x[opt][k] for x in sal]))
                    for k in ("candidates_before", "candidates_after", "true_regions_kept")
                }
                for opt in ("option1", "option2")
            }
        results["per_strategy"][s] = per
    main = "conditional_lfii" if "conditional_lfii" in config.strategies else config.strategies[-1]
    results["salience"] = copy.deepcopy(results["per_strategy"][main].get("salience", {}))
    for _opt, v in results["salience"].items():
        before = v["candidates_before"]
        v["reduction"] = round(1 - v["candidates_after"] / before, 4) if before else None
        v["strategy"] = main
        v["n_seeds"] = min(config.salience_seeds, config.seeds)
    results["thesis"] = {"table8": THESIS_TABLE8, "table9": THESIS_TABLE9}
    results["targets_met"] = _targets(results, config)
    return results


def _targets(results: dict[str, Any], config: Config) -> dict[str, bool]:
    """Issue targets: conditional LfII best (ties allowed) in regions 1–3 of both tables; against no
    interventions (issue 19): at least as good in Table 8 and better in Table 9, every region."""
    if "conditional_lfii" not in config.strategies:
        return {}
    out, t8, t9 = {}, results["table8"], results["table9"]
    for name, t in (("table8", t8), ("table9", t9)):
        for k in (1, 2, 3):
            out[f"{name}_region{k}"] = all(t["conditional_lfii"][k] >= t[s][k] - 1e-9 for s in t)
    for k in range(len(t8.get("none", []))):
        out[f"vs_none_table8_region{k}"] = t8["conditional_lfii"][k] >= t8["none"][k] - 1e-9
        out[f"vs_none_table9_region{k}"] = t9["conditional_lfii"][k] > t9["none"][k]
    return out


def _figures(cells: list[dict[str, Any]], config: Config, out_dir: Path) -> list[str]:
    lead = config.demonstrators[0]
    firsts = {c["strategy"]: c for c in cells if "figure" in c and c["demonstrator"] == lead}
    firsts = {s: firsts[s] for s in config.strategies if s in firsts}
    paths = [str(salience_figure(firsts, out_dir / f"{NAME}_fig35.png")),
             str(demonstrations_figure(firsts, out_dir / f"{NAME}_fig36.png"))]
    records = {f"{c['demonstrator']}_{c['strategy']}": c["video"] for c in cells if "video" in c}
    strips = [f"{d}_conditional_lfii" for d in config.demonstrators]
    return paths + [str(out_dir / n) for n in demonstration_videos(records, out_dir, f"{NAME}_demo", strips)]


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    """All (strategy, seed) cells → Tables 8–9, salience summary, figures, ``lfii-navigation.json``."""
    t0 = time.perf_counter()
    split = seed_split(config)
    seeds = list(split.evaluation)
    cells = [
        {"strategy": s, "seed": seed, "seed_index": i, "config": config, "demonstrator": d}
        for d in config.demonstrators
        for i, seed in enumerate(seeds)
        for s in config.strategies
    ]
    # Salience cells are the slow ones: start them first so the pool stays busy.
    cells.sort(key=lambda c: c["seed_index"] >= config.salience_seeds)
    outputs = run_cells(run_cell, cells, backend, desc=NAME)
    t_cells = time.perf_counter() - t0
    lead, *others = config.demonstrators
    results = _aggregate([c for c in outputs if c["demonstrator"] == lead], config)
    results["demonstrator"] = lead
    for d in others:
        results[d] = _aggregate([c for c in outputs if c["demonstrator"] == d], config)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    results["figures"] = _figures(outputs, config, out_dir)
    results["cells"] = [{k: v for k, v in c.items() if k not in ("figure", "video")} for c in outputs]
    durations = {"cells_s": t_cells, "total_s": time.perf_counter() - t0}
    write_results(out_dir, NAME, results, config=config, seeds=split.to_json(), durations=durations)
    return results


__all__ = ["Config", "make_config", "run", "run_cell"]
