"""§3.4.1 / §3.5.1, Fig 16-17: Eq. 10 composition on the random walk, noise sensitivity and baselines.

``skillweave reproduce random-walk [--quick]`` writes ``random-walk.json``, ``random-walk-fig16.png``,
``random-walk-fig16-trace.json``, ``random-walk-fig17.png`` and ``random-walk-baselines.png``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from skillweave.compose import Composer, ComposerConfig, plot_trace
from skillweave.compose.baselines import SMDPQConfig, SMDPQLearner, run_fixed_policy
from skillweave.core.results import SeedSplit, rate_with_interval, seed_ranges, write_results
from skillweave.sweep import SweepBackend, chunks, run_cells
from skillweave.tasks.random_walk import THESIS_SKILLS, RandomWalkEnv, make_thesis_skills, oracle_composer
from skillweave.tasks.random_walk.figures import plot_baselines, plot_heatmap

NAME = "random-walk"
# Seeds the development runs looked at (the pre-issue-17 defaults, offset 0: walk19 0-199, heatmap 1000-1049,
# baselines 5000-5099, SMDP-Q training seeds 0-4, the test's and --quick's subsets of them): design seeds.
DESIGN_SEEDS = seed_ranges((0, 200), (1000, 1050), (5000, 5100))
EVALUATION_OFFSET = 20_000  # fresh: walk19 20000+, heatmap 21000+, baselines 25000+, SMDP-Q 20000+


@dataclass(frozen=True)
class Config:
    """Random-walk reproduction settings (defaults: the full run)."""

    horizon: int = 10  # n, §3.5.2
    n_samples: int = 1  # one sampled prediction per controller, as drawn in Fig 16
    walk19_noise: float = 0.2  # p = q = 0.2 in the 19-state run (§3.4.1)
    walk19_seeds: int = 200
    walk100_states: int = 100
    grid: tuple[float, ...] = tuple(np.round(np.linspace(0.0, 0.5, 11), 3))
    heatmap_seeds: int = 50
    baseline_seeds: int = 100
    smdp_train_episodes: int = 2000
    smdp_eval_every: int = 25
    smdp_alpha: float = 0.3
    smdp_eval_seeds: int = 20
    max_activations: int = 1000
    max_steps_per_activation: int = 1000
    seed: int = EVALUATION_OFFSET  # first evaluation seed; every seed below is an offset from it
    design_seeds: tuple[int, ...] = DESIGN_SEEDS
    quick: bool = False


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    cfg = Config()
    if quick:
        cfg = replace(cfg, walk19_seeds=60, grid=tuple(np.round(np.linspace(0.0, 0.5, 6), 3)),
                      heatmap_seeds=20, baseline_seeds=40, smdp_train_episodes=1500, quick=True)
    if seeds is not None:
        cfg = replace(cfg, walk19_seeds=seeds, heatmap_seeds=seeds, baseline_seeds=seeds)
    seed_split(cfg)  # disjoint, or a clear error before any work
    return cfg


def _smdp_seeds(cfg: Config) -> list[int]:
    return [cfg.seed + s for s in range(3 if cfg.quick else 5)]


def seed_split(cfg: Config) -> SeedSplit:
    """Design seeds (``cfg.design_seeds``) and the evaluation seeds this config runs, by role."""
    roles = {
        "walk19": [cfg.seed + i for i in range(cfg.walk19_seeds)],
        "heatmap": [cfg.seed + 1000 + i for i in range(cfg.heatmap_seeds)],
        "baselines": [cfg.seed + 5000 + i for i in range(cfg.baseline_seeds)],
        "smdp_q_training": _smdp_seeds(cfg),
    }
    return SeedSplit(
        tuple(cfg.design_seeds),
        tuple(s for v in roles.values() for s in v),
        note="environment seeds of the walk (and of the oracle's noise); smdp_q_training: SMDP Q-learning "
        "training seeds (training episodes seed*100000+ep, greedy evaluation 10000+seed*1000+i)",
        roles=roles,
    )


def composer_for(n_states: int, dyn_noise: float, goal_noise: float, seed: int, cfg: Config) -> Composer:
    """The Eq. 10 composer over the five thesis controllers with noisy oracle models."""
    return oracle_composer(n_states, dyn_noise, goal_noise, seed,
                           ComposerConfig(horizon=cfg.horizon, n_samples=cfg.n_samples,
                                          max_activations=cfg.max_activations,
                                          max_steps_per_activation=cfg.max_steps_per_activation))


def composed_cell(n_states: int, dyn_noise: float, goal_noise: float, seeds: list[int],
                  cfg: Config) -> list[tuple[int, bool]]:
    """(activations needed to reach the goal — the budget where it was not reached —, reached) per seed."""
    out = []
    for seed in seeds:
        trace = composer_for(n_states, dyn_noise, goal_noise, seed, cfg).run(RandomWalkEnv(n_states), seed=seed)
        out.append((trace.n_activations if trace.success else cfg.max_activations, bool(trace.success)))
    return out


def _acts(cells: list[list[tuple[int, bool]]]) -> np.ndarray:
    return np.array([a for c in cells for a, _ in c], dtype=float)


def baseline_cell(n_states: int, mode: str, seeds: list[int], cfg: Config) -> list[tuple[int, bool]]:
    """Single-skill (``mode`` = skill name) or uniform-random (``mode`` = 'uniform_random') sequencing."""
    skills = make_thesis_skills(n_states)
    names = [s.name for s in skills]
    if mode == "uniform_random":
        def select(_: int, rng: np.random.Generator) -> int:
            return int(rng.integers(len(skills)))
    else:
        idx = names.index(mode)

        def select(_: int, rng: np.random.Generator) -> int:
            return idx
    env = RandomWalkEnv(n_states)
    stats = [run_fixed_policy(env, skills, select, s, cfg.max_activations, cfg.max_steps_per_activation)
             for s in seeds]
    return [(st.activations, st.success) for st in stats]


def smdp_cell(n_states: int, target: float, seed: int, cfg: Config) -> dict[str, Any]:
    """Train SMDP Q-learning and record when its greedy policy matches the composer's activations."""
    skills = make_thesis_skills(n_states)
    learner = SMDPQLearner(n_states + 2, skills, SMDPQConfig(alpha=cfg.smdp_alpha, max_activations=cfg.max_activations,
                                                              max_steps_per_activation=cfg.max_steps_per_activation))
    env = RandomWalkEnv(n_states)
    eval_seeds = [10_000 + seed * 1000 + i for i in range(cfg.smdp_eval_seeds)]
    curve: list[tuple[int, float]] = [(0, learner.evaluate(env, eval_seeds))]
    matched = None
    for ep in range(1, cfg.smdp_train_episodes + 1):
        learner.train_episode(env, seed=seed * 100_000 + ep)
        if ep % cfg.smdp_eval_every == 0:
            m = learner.evaluate(env, eval_seeds)
            curve.append((ep, m))
            if matched is None and m <= target:
                matched = ep
    return {"episodes_to_match": matched, "curve": curve}


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    durations: dict[str, float] = {}
    cfg = config

    # -- 19-state walk: Fig 16 ----------------------------------------------------------------------------
    split = seed_split(cfg)
    seeds19 = split.roles["walk19"]
    seed_chunks = chunks(seeds19, 8)
    noisy = run_cells(composed_cell, [dict(n_states=19, dyn_noise=cfg.walk19_noise, goal_noise=cfg.walk19_noise,
                                           seeds=c, cfg=cfg) for c in seed_chunks], backend, "walk19 noisy")
    clean = run_cells(composed_cell, [dict(n_states=19, dyn_noise=0.0, goal_noise=0.0, seeds=c, cfg=cfg)
                                      for c in seed_chunks], backend, "walk19 clean")
    acts19, acts19_clean = _acts(noisy), _acts(clean)
    trace = composer_for(19, cfg.walk19_noise, cfg.walk19_noise, cfg.seed, cfg).run(RandomWalkEnv(19), seed=cfg.seed)
    trace.to_json(out_dir / f"{NAME}-fig16-trace.json")
    plot_trace(trace, out_dir / f"{NAME}-fig16.png",
               title=f"19-state walk, p = q = {cfg.walk19_noise}: {trace.n_activations} activations (seed {cfg.seed})")
    durations["walk19"] = time.perf_counter() - t0

    # -- 100-state walk: Fig 17 heatmap -----------------------------------------------------------------
    t1 = time.perf_counter()
    N = cfg.walk100_states
    grid = list(cfg.grid)
    hm_seeds = split.roles["heatmap"]
    cells = [dict(n_states=N, dyn_noise=p, goal_noise=q, seeds=hm_seeds, cfg=cfg) for p in grid for q in grid]
    res = run_cells(composed_cell, cells, backend, f"walk{N} heatmap")
    mean_grid = np.array([_acts([r]).mean() for r in res]).reshape(len(grid), len(grid))
    median_grid = np.array([np.median(_acts([r])) for r in res]).reshape(len(grid), len(grid))
    plot_heatmap(mean_grid, grid, out_dir / f"{NAME}-fig17.png", N, cfg.heatmap_seeds)
    durations["heatmap"] = time.perf_counter() - t1
    walk100_mean = float(mean_grid[0, 0])

    # -- baselines on the 100-state walk, noise-free ----------------------------------------------------
    t2 = time.perf_counter()
    b_seeds = split.roles["baselines"]
    modes = [s.name for s in THESIS_SKILLS] + ["uniform_random"]
    bres = run_cells(baseline_cell, [dict(n_states=N, mode=m, seeds=b_seeds, cfg=cfg) for m in modes],
                     backend, "baselines")
    baselines: dict[str, dict[str, float]] = {}
    for m, r in zip(modes, bres):
        acts = np.array([a for a, _ in r], dtype=float)
        ok = np.array([s for _, s in r], dtype=bool)
        baselines[m] = {
            "mean_activations": float(acts.mean()),
            **rate_with_interval(int(ok.sum()), len(ok)),
            "n_seeds": len(ok),
            "mean_activations_successful": float(acts[ok].mean()) if ok.any() else None,
            "n_training_seeds": 0,  # nothing is trained: fixed selection rules
        }
    composed_b = run_cells(composed_cell, [dict(n_states=N, dyn_noise=0.0, goal_noise=0.0, seeds=c, cfg=cfg)
                                           for c in chunks(b_seeds, 8)], backend, "composed")
    composed_acts = _acts(composed_b)
    composed_ok = [ok for c in composed_b for _, ok in c]
    baselines["composed_eq10"] = {"mean_activations": float(composed_acts.mean()),
                                  **rate_with_interval(int(np.sum(composed_ok)), len(composed_ok)),
                                  "n_seeds": len(composed_ok), "n_training_seeds": 0}  # oracle models
    durations["baselines"] = time.perf_counter() - t2

    # -- SMDP Q-learning over the same options -----------------------------------------------------------
    t3 = time.perf_counter()
    target = float(composed_acts.mean()) * 1.05
    smdp_seeds = split.roles["smdp_q_training"]
    sres = run_cells(smdp_cell, [dict(n_states=N, target=target, seed=s, cfg=cfg) for s in smdp_seeds],
                     backend, "SMDP Q-learning")
    matched = [r["episodes_to_match"] for r in sres]
    final = [r["curve"][-1][1] for r in sres]
    durations["smdp_q"] = time.perf_counter() - t3
    plot_baselines(baselines, sres, target, out_dir / f"{NAME}-baselines.png")
    durations["total"] = time.perf_counter() - t0

    results = {
        "walk19": {
            "median_activations": float(np.median(acts19)),
            "mean_activations": float(acts19.mean()),
            "dyn_noise": cfg.walk19_noise,
            "goal_noise": cfg.walk19_noise,
            "median_activations_noise_free": float(np.median(acts19_clean)),
            "mean_activations_noise_free": float(acts19_clean.mean()),
            "n_seeds": len(seeds19),
            **rate_with_interval(sum(ok for c in noisy for _, ok in c), len(seeds19)),
            "noise_free": rate_with_interval(sum(ok for c in clean for _, ok in c), len(seeds19)),
            "n_training_seeds": 0,  # oracle models with injected noise: nothing is trained
            "fig16_sequence": trace.sequence,
            "fig16_seed": cfg.seed,
        },
        "walk100": {"mean_activations": walk100_mean, "median_activations": float(median_grid[0, 0]),
                    "n_seeds": cfg.heatmap_seeds, "n_training_seeds": 0},
        "heatmap": {
            "dyn_noise": grid,
            "goal_noise": grid,
            "mean_activations": mean_grid.tolist(),
            "median_activations": median_grid.tolist(),
            "rows": "dyn_noise",
            "min": float(mean_grid.min()),
            "max": float(mean_grid.max()),
            "dyn_noise_only_max": float(mean_grid[-1, 0]),
            "goal_noise_only_max": float(mean_grid[0, -1]),
        },
        "baselines": baselines,
        "smdp_q": {
            "episodes_to_match": _median_or_none(matched),
            "episodes_to_match_per_seed": matched,
            "target_activations": target,
            "final_greedy_mean_activations": final,
            "train_episodes": cfg.smdp_train_episodes,
            "n_training_seeds": len(smdp_seeds),
            "training_seeds": smdp_seeds,
            "curves": [r["curve"] for r in sres],
        },
    }
    write_results(out_dir, NAME, results, config=cfg, seeds=split.to_json(), durations=durations,
                  backend=backend.kind)
    _print_summary(results)
    return results


def _median_or_none(xs: list[int | None]) -> float | None:
    vals = [x for x in xs if x is not None]
    if len(vals) * 2 <= len(xs):  # fewer than half matched: report no match
        return None
    return float(np.median([x if x is not None else np.inf for x in xs]))


def _print_summary(r: dict[str, Any]) -> None:
    con = Console()
    t = Table(title="random walk (Eq. 10 composer)")
    t.add_column("quantity")
    t.add_column("ours", justify="right")
    t.add_column("thesis", justify="right")
    t.add_row("19 states, p=q=0.2: median activations", f"{r['walk19']['median_activations']:.1f}", "4")
    t.add_row("19 states, noise-free: median", f"{r['walk19']['median_activations_noise_free']:.1f}", "-")
    t.add_row("100 states, noise-free: mean", f"{r['walk100']['mean_activations']:.1f}", "≈12 (optimal)")
    t.add_row("100 states heatmap range", f"{r['heatmap']['min']:.0f}-{r['heatmap']['max']:.0f}", "8-72")
    t.add_row("SMDP-Q episodes to match", str(r["smdp_q"]["episodes_to_match"]), "-")
    for k, v in r["baselines"].items():
        t.add_row(f"baseline {k}", f"{v['mean_activations']:.1f} ({v['success_rate']:.0%})", "-")
    con.print(t)
