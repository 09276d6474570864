"""§3.3 with learned models: a Goal Score Estimator (MDN) and per-skill latent dynamics compose a
planner, two DMPs and an image policy on the fast StageTask testbed; plus the random walk with learned
models.

``skillweave reproduce learned-composition [--quick]`` writes ``learned-composition.json``,
``learned-composition-gse.png`` (held-out goal-score traces), ``learned-composition-dynamics.png``
(decoded predicted futures next to the real frames), ``learned-composition-trace.png`` and the trained
models under ``models/``.

Pipeline: scripted demonstrations → BC image policy, DMPs → each skill's own rollouts → VAE over all
frames → per-skill latent dynamics (stride ``dynamics_stride`` env steps per dynamics step) and the GSE
on the VAE latents of 5 full-task demonstrations → Eq. 10 composition over ``seeds`` evaluation seeds.
``--quick`` uses fewer evaluation seeds; the models and the code path are the same.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig, plot_trace
from skillweave.core.results import SeedSplit, seed_ranges, write_results
from skillweave.dynamics import MLPDynamics
from skillweave.dynamics.inspect import plot_predictions
from skillweave.representation import VAE, VAEStateEncoder
from skillweave.scoring import GoalScoreEstimator, spearman
from skillweave.scoring.inspect import gse_metrics, plot_gse_traces
from skillweave.scoring.oracle import ProgressOracle
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.random_walk.learned import fit_dynamics, fit_goal_scorer
from skillweave.tasks.random_walk.metrics import composed_walks
from skillweave.tasks.stage import IMAGE_KEY, StageTaskEnv
from skillweave.tasks.stage.library import SKILL_NAMES
from skillweave.tasks.stage.metrics import dynamics_metrics, success_summary, top_sequences
from skillweave.tasks.stage.models import StageModelsConfig, library, train_models, training_seeds

NAME = "learned-composition"
# Design seeds (issue 17): the pre-issue-17 evaluation seeds, StageTask resets 100000-100199 (the distractor
# was swapped after --quick runs on the first 50, docs/learned-models.md) and the learned random walk's
# 0-99. The models' own training resets (10000+, 20000+, 50000+, 60000+, 70000+) are added per config.
DESIGN_SEEDS = seed_ranges((100_000, 100_200))
RANDOM_WALK_DESIGN_SEEDS = seed_ranges((0, 100))
EVALUATION_OFFSET = 200_000  # fresh, and clear of every training reset (20000+ holds the held-out demos)


@dataclass(frozen=True)
class RandomWalkLearnedConfig:
    """Random walk with learned models: dynamics fitted from each controller's rollouts, GSE from demos."""

    n_states: int = 19
    rollouts_per_skill: int = 100
    n_demos: int = 5
    demo_right_prob: float = 0.8
    seeds: int = 100
    horizon: int = 10
    n_samples: int = 16
    oracle_noise: float = 0.2
    dynamics_epochs: int = 80
    seed_offset: int = EVALUATION_OFFSET  # evaluation walks: seeds seed_offset, seed_offset + 1, ...
    design_seeds: tuple[int, ...] = RANDOM_WALK_DESIGN_SEEDS


@dataclass(frozen=True)
class Config(StageModelsConfig):
    """Settings of the learned-composition reproduction (defaults: the full run); the models' data sizes
    and settings are :class:`~skillweave.tasks.stage.models.StageModelsConfig`'s."""

    seeds: int = 200
    nstep: int = 5
    seeds_per_cell: int = 25
    random_walk: RandomWalkLearnedConfig = field(default_factory=RandomWalkLearnedConfig)
    torch_threads: int = 1
    seed_offset: int = EVALUATION_OFFSET  # evaluation episodes: StageTask seeds seed_offset, seed_offset + 1, ...
    design_seeds: tuple[int, ...] = DESIGN_SEEDS
    quick: bool = False


def make_config(quick: bool = False, seeds: int | None = None) -> Config:
    """Full run: 200 evaluation seeds; ``quick``: 50 (same models)."""
    cfg = Config()
    if quick:
        cfg = replace(cfg, seeds=50, quick=True, random_walk=replace(cfg.random_walk, seeds=50))
    if seeds is not None:
        cfg = replace(cfg, seeds=seeds, random_walk=replace(cfg.random_walk, seeds=seeds))
    seed_split(cfg)  # disjoint, or a clear error before any work
    return cfg


def seed_split(cfg: Config) -> SeedSplit:
    """Design seeds (declared + training resets) and the evaluation seeds this config runs, by role."""
    rw = cfg.random_walk
    roles = {
        "composition": [cfg.seed_offset + i for i in range(cfg.seeds)],
        "random_walk": [rw.seed_offset + i for i in range(rw.seeds)],
    }
    design = (*cfg.design_seeds, *training_seeds(cfg), *rw.design_seeds, *range(rw.rollouts_per_skill))
    return SeedSplit(
        design,
        tuple(s for v in roles.values() for s in v),
        note=f"(data seed, episode seed) pairs: data seed {cfg.data_seed} trains every model; the lists hold "
        "episode seeds: StageTask resets (composition; design also holds the training resets) and RandomWalk "
        "resets (random_walk; design also holds its rollout resets)",
        roles=roles,
    )


# -- evaluation --------------------------------------------------------------------------------------------
def eval_cell(models: str, seeds: list[int], mode: str, cfg: Config) -> list[dict[str, Any]]:
    """Run composed episodes; ``mode`` is ``"composed"``, a skill name, or ``"a+b"`` for a sub-library."""
    torch.set_num_threads(1)
    m = Path(models)
    skills = library(m, cfg)
    if not mode.startswith("composed"):
        names = mode.split("+")
        skills = [s for s in skills if s.name in names]
    vae = VAE.load(m / "vae")
    composer = Composer(skills, GoalScoreEstimator.load(m / "gse"), VAEStateEncoder(vae, IMAGE_KEY), cfg.composer)
    out = []
    for seed in seeds:
        t0 = time.perf_counter()
        trace = composer.run(StageTaskEnv(cfg.env), seed=seed)
        out.append({"seed": seed, "success": trace.success, "activations": trace.n_activations,
                    "chosen": [d.chosen for d in trace.decisions if d.outcome is not None],
                    "stop_reason": trace.stop_reason, "seconds": time.perf_counter() - t0,
                    "trace": trace if seed == seeds[0] and mode == "composed" else None})
    return out


def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    """Train the models, evaluate composition and single skills, run the learned random walk."""
    cfg = config
    split = seed_split(cfg)  # before any training: evaluation seeds disjoint from the design seeds
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    models = out_dir / "models"
    torch.set_num_threads(cfg.torch_threads)
    t_all = time.perf_counter()
    durations: dict[str, Any] = {}
    ev = train_models(cfg, models, durations)

    gse = gse_metrics(ev["gse"], ev["held_latent"])
    gse_img = gse_metrics(ev["gse_image"], ev["held_demos"])
    uni = gse_metrics(ev["unimodal"], ev["held_latent"])
    dyn = dynamics_metrics(models, {n: d["held_latents"] for n, d in ev["dynamics"].items()},
                           cfg.dynamics_stride, cfg.nstep)
    plot_gse_traces(ev["gse"], ev["held_latent"], out_dir / f"{NAME}-gse.png")
    dyn_models = {n: MLPDynamics.load(models / "dynamics" / n) for n in ev["dynamics"]}
    plot_predictions(ev["vae"], dyn_models, {n: d["held_images"][0] for n, d in ev["dynamics"].items()},
                     cfg.dynamics_stride, cfg.nstep, out_dir / f"{NAME}-dynamics.png")

    t0 = time.perf_counter()
    seeds = split.roles["composition"]
    chunks = [seeds[i : i + cfg.seeds_per_cell] for i in range(0, len(seeds), cfg.seeds_per_cell)]
    modes = ["composed", *SKILL_NAMES, "planner_reach+dmp_transport"]
    cells = [{"models": str(models), "seeds": c, "mode": mode, "cfg": cfg} for mode in modes for c in chunks]
    res = run_cells(eval_cell, cells, backend, desc=NAME)
    by_mode: dict[str, list[dict[str, Any]]] = {m: [] for m in modes}
    for cell, rows in zip(cells, res):
        by_mode[cell["mode"]] += rows
    durations["eval_s"] = time.perf_counter() - t0
    composed_rows = by_mode["composed"]
    trace = next(r["trace"] for r in composed_rows if r["trace"] is not None)
    plot_trace(trace, out_dir / f"{NAME}-trace.png", value="score",
               title="learned composition: expected goal score of each skill's predicted future")
    trace.to_json(out_dir / f"{NAME}-trace.json")
    composed = success_summary(composed_rows)
    composed["mean_episode_s"] = float(np.mean([r["seconds"] for r in composed_rows]))
    composed["sequences"] = top_sequences(composed_rows)

    t0 = time.perf_counter()
    rw = random_walk_learned(cfg.random_walk, cfg.data_seed)
    durations["random_walk_s"] = time.perf_counter() - t0
    durations["total_s"] = time.perf_counter() - t_all

    results = {
        "n_train_demos": cfg.n_train_demos,
        "n_training_seeds": 1,  # data seed cfg.data_seed trains every model behind every figure here
        "gse": gse,
        "gse_unimodal": uni,
        "gse_image": gse_img,
        "dynamics": dyn,
        "composed": composed,
        "single_skill": {n: success_summary(by_mode[n]) for n in SKILL_NAMES},
        "baselines": {"planner_dmp_sequence": success_summary(by_mode["planner_reach+dmp_transport"])},
        "random_walk": rw,
        "training": durations,
        "targets": {
            "gse_spearman_ge_0.9": gse["spearman_heldout"] >= 0.9,
            "composed_ge_0.95": composed["success_rate"] >= 0.95 and cfg.seeds >= 50,
            "singles_le_0.5": all(success_summary(by_mode[n])["success_rate"] <= 0.5 for n in SKILL_NAMES),
            "dynamics_below_copy_last": dyn["nstep_error"] < dyn["copy_last_error"],
        },
    }
    write_results(out_dir, NAME, results, config=dataclasses.asdict(cfg), seeds=split.to_json(),
                  durations=durations)
    return results


def random_walk_learned(cfg: RandomWalkLearnedConfig, seed: int = 0) -> dict[str, Any]:
    """Eq. 10 on the random walk with dynamics fitted to each controller's rollouts and a GSE fitted to
    demonstrations, beside the (noise-free and noisy) oracle models."""
    rng = np.random.default_rng(seed)
    n = cfg.n_states
    learned = fit_dynamics(n, cfg.rollouts_per_skill, cfg.dynamics_epochs, rng, seed)
    gse = fit_goal_scorer(n, cfg.n_demos, cfg.demo_right_prob, rng, seed)
    states = np.arange(1, n + 2, dtype=np.float64)[:, None]
    rho = spearman(gse.score(states), states[:, 0])

    composer = ComposerConfig(horizon=cfg.horizon, n_samples=cfg.n_samples, max_activations=200,
                              max_steps_per_activation=10 * n)
    seeds = range(cfg.seed_offset, cfg.seed_offset + cfg.seeds)
    return {
        "n_states": n,
        "gse_spearman_states": rho,
        "learned": composed_walks(n, seeds, composer, lambda k: gse, learned),
        "oracle": composed_walks(n, seeds, composer, lambda k: ProgressOracle(1, n + 1)),
        f"oracle_noise_{cfg.oracle_noise}": composed_walks(
            n, seeds, composer,
            lambda k: ProgressOracle(1, n + 1, noise=cfg.oracle_noise, rng=np.random.default_rng([k, 1])),
            noise=cfg.oracle_noise,
        ),
    }


def demo_section(out_dir: Path) -> dict[str, Any]:
    """A < 60 s version for ``skillweave demo``: the same code path with less data and a tiny evaluation."""
    cfg = replace(
        make_config(quick=True, seeds=10),
        n_bc_demos=150,
        rollouts_per_skill=15,
        vae_max_frames=600,
        seeds_per_cell=10,
        vae=replace(Config().vae, epochs=15),
        policy=replace(Config().policy, epochs=15),
        dynamics=replace(Config().dynamics, epochs=80),
        gse_image=replace(Config().gse_image, epochs=30),
        random_walk=replace(RandomWalkLearnedConfig(), seeds=10, rollouts_per_skill=60, dynamics_epochs=60),
    )
    r = run(cfg, Path(out_dir), SweepBackend(workers=1, progress=False))
    return {
        "gse.spearman_heldout": r["gse"]["spearman_heldout"],
        "gse.coverage_90": r["gse"]["coverage_90"],
        "dynamics.nstep_error": r["dynamics"]["nstep_error"],
        "dynamics.copy_last_error": r["dynamics"]["copy_last_error"],
        "composed.success_rate": r["composed"]["success_rate"],
        "random_walk.learned.median_activations": r["random_walk"]["learned"]["median_activations"],
    }
