"""The StageTask's learned models and how they are trained: scripted demonstrations → behaviour-cloned
insert policy and DMPs → each skill's own rollouts → a VAE over all frames → per-skill latent dynamics
(``dynamics_stride`` env steps per dynamics step) and Goal Score Estimators on the VAE latents and on the
images of full-task demonstrations. Every model is fitted on data seed ``data_seed``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from skillweave.compose import ComposerConfig
from skillweave.core.episode import Episode
from skillweave.core.skill import Skill
from skillweave.data import save_episodes
from skillweave.dynamics import DynamicsTrainConfig, MLPDynamics
from skillweave.representation import VAE, VAEConfig
from skillweave.scoring import GoalScoreEstimator, GSEConfig
from skillweave.skills.dmp import DMPConfig, DMPModel
from skillweave.skills.neural import NeuralPolicy, NeuralPolicyConfig
from skillweave.tasks.stage.demonstrator import demonstrations, insertion_episodes, transport_paths
from skillweave.tasks.stage.env import IMAGE_KEY, StageTaskConfig
from skillweave.tasks.stage.library import SKILL_NAMES, LibraryConfig, make_library, skill_rollouts, stride_transitions

LATENT_KEY = "observation.latent"


@dataclass(frozen=True)
class StageModelsConfig:
    """Data sizes and model settings of the StageTask's learned models (the reproduction's Config extends
    it). ``composer``'s per-activation step cap also bounds each skill's training rollouts."""

    n_train_demos: int = 5
    n_heldout_demos: int = 5
    n_bc_demos: int = 200
    n_dmp_demos: int = 20
    rollouts_per_skill: int = 100
    heldout_rollout_fraction: float = 0.2
    vae_max_frames: int = 1000
    dynamics_stride: int = 3
    env: StageTaskConfig = field(default_factory=StageTaskConfig)
    vae: VAEConfig = field(
        default_factory=lambda: VAEConfig(
            latent_dim=8,
            feature_dim=64,
            epochs=30,
            beta=0.1,
            recon_sigma=0.05,
            foreground_weight=10.0,
            batch_size=32,
            decoder="conv",
        )
    )
    gse: GSEConfig = field(default_factory=lambda: GSEConfig(feature_keys=(LATENT_KEY,), epochs=200, input_noise=0.3))
    gse_image: GSEConfig = field(
        default_factory=lambda: GSEConfig(feature_keys=(IMAGE_KEY,), epochs=100, patience=10, val_fraction=0.15)
    )
    policy: NeuralPolicyConfig = field(
        default_factory=lambda: NeuralPolicyConfig(image_key=IMAGE_KEY, epochs=20, latent_dim=16, batch_size=64)
    )
    dynamics: DynamicsTrainConfig = field(default_factory=lambda: DynamicsTrainConfig(epochs=150))
    dynamics_hidden: int = 128
    dynamics_mixtures: int = 1
    composer: ComposerConfig = field(
        default_factory=lambda: ComposerConfig(
            horizon=10, n_samples=16, max_activations=15, max_steps_per_activation=80, no_applicable="stop"
        )
    )
    insert_rollouts: int = 120
    goal_margin: float = 0.05
    insert_max_steps: int = 30
    insert_domain: float = 0.2
    data_seed: int = 0  # the one training seed: every model is fitted on data seed 0 (n_training_seeds = 1)


def training_seeds(cfg: StageModelsConfig) -> list[int]:
    """The StageTask resets the models are trained on (demonstrations and each skill's rollouts)."""
    seeds = [10_000 + i for i in range(cfg.n_train_demos)] + [20_000 + i for i in range(cfg.n_heldout_demos)]
    seeds += [50_000 + i for i in range(cfg.n_bc_demos)] + [60_000 + i for i in range(cfg.n_dmp_demos)]
    for k, name in enumerate(SKILL_NAMES):
        n = cfg.insert_rollouts if name == "cnn_insert" else cfg.rollouts_per_skill
        seeds += [70_000 + 1000 * k + i for i in range(n)]
    return seeds


def library(models: Path, cfg: StageModelsConfig, with_dynamics: bool = True) -> list[Skill]:
    """The StageTask skill library from the checkpoints under ``models``, with ``cfg``'s domains and caps."""
    return make_library(models, cfg.env, LibraryConfig(cfg.goal_margin, cfg.insert_domain, cfg.insert_max_steps),
                        with_dynamics)


def train_models(cfg: StageModelsConfig, models: Path, log: dict[str, Any]) -> dict[str, Any]:
    """Collect data and train every learned model; checkpoints go to ``models``; returns eval data."""
    rng = np.random.default_rng(cfg.data_seed)
    torch.manual_seed(cfg.data_seed)
    t0 = time.perf_counter()
    train_demos = demonstrations(cfg.env, rng, cfg.n_train_demos, 10_000)
    held_demos = demonstrations(cfg.env, rng, cfg.n_heldout_demos, 20_000)
    save_episodes(models.parent / "data" / "heldout_demos", held_demos)
    bc = insertion_episodes(cfg.env, rng, cfg.n_bc_demos)
    trajs = transport_paths(cfg.env, rng, cfg.n_dmp_demos)
    log["data_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    policy = NeuralPolicy(cfg.policy)
    rep = policy.fit(bc)
    policy.save(models / "cnn_insert")
    log["policy"] = {
        "frames": int(sum(len(e) for e in bc)),
        "seconds": rep.seconds,
        "epochs": rep.epochs_run,
        "final_loss": rep.train_loss[-1],
    }
    dcfg = DMPConfig(execution_time=1.0, dt=0.02)
    DMPModel(2, dcfg).fit(trajs).save(models / "dmp_transport")
    DMPModel(2, dcfg).fit([t[::-1] for t in trajs]).save(models / "dmp_retreat")
    skills = library(models, cfg, with_dynamics=False)
    counts = {n: cfg.insert_rollouts if n == "cnn_insert" else cfg.rollouts_per_skill for n in SKILL_NAMES}
    rollouts = skill_rollouts(skills, cfg.env, counts, rng, cfg.composer.max_steps_per_activation)
    log["skills_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    frames = np.concatenate([e[IMAGE_KEY] for e in train_demos] + [s for v in rollouts.values() for s in v])
    pick = rng.choice(len(frames), min(len(frames), cfg.vae_max_frames), replace=False)
    vae = VAE(cfg.vae)
    rep = vae.fit(frames[pick])
    vae.save(models / "vae")
    log["vae"] = {"frames": len(pick), "seconds": rep.seconds, "final_loss": rep.train_loss[-1]}

    t0 = time.perf_counter()
    dyn_eval: dict[str, Any] = {}
    for name, seqs in rollouts.items():
        z = [vae.encode(s) for s in seqs]
        n_held = max(1, round(cfg.heldout_rollout_fraction * len(z)))
        train_z, held_z = z[n_held:], z[:n_held]
        s, s1, _ = stride_transitions(train_z, cfg.dynamics_stride)
        m = MLPDynamics(cfg.vae.latent_dim, cfg.dynamics_hidden, n_mixtures=cfg.dynamics_mixtures, seed=cfg.data_seed)
        m.fit(s, s1, cfg.dynamics)
        m.save(models / "dynamics" / name)
        dyn_eval[name] = {"held_latents": held_z, "held_images": seqs[:n_held]}
        save_episodes(
            models.parent / "data" / "rollouts" / name,
            [Episode({IMAGE_KEY: im}, {"skill": name}) for im in seqs[:n_held]],
        )
    log["dynamics_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    lat = [Episode({LATENT_KEY: vae.encode(e[IMAGE_KEY])}) for e in train_demos]
    held_lat = [Episode({LATENT_KEY: vae.encode(e[IMAGE_KEY])}, e.metadata) for e in held_demos]
    gse = GoalScoreEstimator(cfg.gse)
    rep = gse.fit(lat)
    gse.save(models / "gse")
    log["gse"] = {"seconds": rep.seconds, "epochs": rep.epochs_run, "stopped_early": rep.stopped_early}
    uni = GoalScoreEstimator(replace(cfg.gse, n_mixtures=1))
    uni.fit(lat)
    img_gse = GoalScoreEstimator(cfg.gse_image)
    rep = img_gse.fit([Episode({IMAGE_KEY: e[IMAGE_KEY]}) for e in train_demos])
    img_gse.save(models / "gse_image")
    log["gse_image"] = {
        "seconds": rep.seconds,
        "epochs": rep.epochs_run,
        "stopped_early": rep.stopped_early,
        "best_epoch": rep.best_epoch,
    }
    log["gse_s"] = time.perf_counter() - t0
    return {
        "vae": vae,
        "gse": gse,
        "unimodal": uni,
        "gse_image": img_gse,
        "held_demos": held_demos,
        "held_latent": held_lat,
        "dynamics": dyn_eval,
    }
