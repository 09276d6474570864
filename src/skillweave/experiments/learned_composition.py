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

import gymnasium as gym
import numpy as np
import torch

from skillweave.compose import Composer, ComposerConfig, plot_trace, run_activation
from skillweave.core.episode import Episode
from skillweave.core.results import SeedSplit, rate_with_interval, seed_ranges, write_results
from skillweave.core.skill import Skill
from skillweave.data import save_episodes
from skillweave.dynamics import DynamicsTrainConfig, MLPDynamics
from skillweave.dynamics.inspect import dynamics_error, plot_predictions
from skillweave.envs.stage_task import (
    IMAGE_KEY,
    NOMINAL_SLOT,
    STATE_KEY,
    DemonstratorConfig,
    StageTaskConfig,
    StageTaskEnv,
    demonstrate,
)
from skillweave.representation import VAE, VAEConfig, VAEStateEncoder
from skillweave.scoring import GoalScoreEstimator, GSEConfig, spearman
from skillweave.scoring.inspect import gse_metrics, plot_gse_traces
from skillweave.skills.dmp import DMPConfig, DMPModel, DMPSkill
from skillweave.skills.neural import NeuralPolicy, NeuralPolicyConfig, NeuralSkill
from skillweave.skills.planner import WaypointPlannerSkill
from skillweave.sweep import SweepBackend, run_cells

NAME = "learned-composition"
LATENT_KEY = "observation.latent"
HOME_POINT = np.array([0.15, 0.15])
SKILL_NAMES = ("planner_reach", "dmp_transport", "cnn_insert", "dmp_retreat", "planner_home")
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
class Config:
    """Settings of the learned-composition reproduction (defaults: the full run)."""

    seeds: int = 200
    n_train_demos: int = 5
    n_heldout_demos: int = 5
    n_bc_demos: int = 200
    n_dmp_demos: int = 20
    rollouts_per_skill: int = 100
    heldout_rollout_fraction: float = 0.2
    vae_max_frames: int = 1000
    dynamics_stride: int = 3
    nstep: int = 5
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
    seeds_per_cell: int = 25
    random_walk: RandomWalkLearnedConfig = field(default_factory=RandomWalkLearnedConfig)
    torch_threads: int = 1
    data_seed: int = 0  # the one training seed: every model is fitted on data seed 0 (n_training_seeds = 1)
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


def training_seeds(cfg: Config) -> list[int]:
    """The StageTask resets the models are trained on (demonstrations and each skill's rollouts)."""
    seeds = [10_000 + i for i in range(cfg.n_train_demos)] + [20_000 + i for i in range(cfg.n_heldout_demos)]
    seeds += [50_000 + i for i in range(cfg.n_bc_demos)] + [60_000 + i for i in range(cfg.n_dmp_demos)]
    for k, name in enumerate(SKILL_NAMES):
        n = cfg.insert_rollouts if name == "cnn_insert" else cfg.rollouts_per_skill
        seeds += [70_000 + 1000 * k + i for i in range(n)]
    return seeds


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


# -- skills of the testbed ---------------------------------------------------------------------------------
def _held(s: dict[str, np.ndarray]) -> bool:
    return bool(s[STATE_KEY][4] > 0.5)


def _to_velocity(speed: float):
    def to_env(target: np.ndarray, shared: dict[str, np.ndarray]) -> np.ndarray:
        step = (np.asarray(target) - shared[STATE_KEY][:2]) / speed
        return np.array([*np.clip(step, -1, 1), 1.0], np.float32)

    return to_env


def build_skills(models: Path, cfg: Config, with_dynamics: bool = True) -> list[Skill]:
    """The library: planner (reach), DMP (transport), CNN (insert) and two distractors: a DMP that carries
    the block back (retreat) and a planner that returns the gripper home (with the block if held)."""
    v = cfg.env.max_speed
    to_env = _to_velocity(v)
    dyn = {n: MLPDynamics.load(models / "dynamics" / n) if with_dynamics else None for n in SKILL_NAMES}
    policy = NeuralPolicy.load(models / "cnn_insert")
    retreat = DMPModel.load(models / "dmp_retreat")

    def away_from(goal: np.ndarray):
        # a skill started at its own goal has nothing to do: its domain excludes the goal region
        return lambda s: bool(np.abs(s[STATE_KEY][:2] - goal).max() > cfg.goal_margin)

    return [
        WaypointPlannerSkill(
            "planner_reach",
            2,
            lambda s: s[STATE_KEY][2:4],
            v,
            dims=[0, 1],
            to_env=to_env,
            can_start=lambda s: not _held(s),
            done=_held,
            dynamics=dyn["planner_reach"],
        ),
        DMPSkill(
            "dmp_transport",
            DMPModel.load(models / "dmp_transport"),
            goal=NOMINAL_SLOT,
            dims=[0, 1],
            to_env=to_env,
            dynamics=dyn["dmp_transport"],
            can_start=lambda s: _held(s) and away_from(NOMINAL_SLOT)(s),
        ),
        NeuralSkill(
            "cnn_insert",
            policy,
            -1.0,
            1.0,
            to_env=lambda a, s: np.array([a[0], a[1], 1.0], np.float32),
            can_start=lambda s: _held(s) and np.abs(s[STATE_KEY][:2] - NOMINAL_SLOT).max() < cfg.insert_domain,
            max_steps=cfg.insert_max_steps,
            dynamics=dyn["cnn_insert"],
        ),
        DMPSkill(
            "dmp_retreat",
            retreat,
            dims=[0, 1],
            to_env=to_env,
            can_start=lambda s: _held(s) and away_from(retreat.demo_goal)(s),
            dynamics=dyn["dmp_retreat"],
        ),
        WaypointPlannerSkill(
            "planner_home",
            2,
            lambda s: HOME_POINT,
            v,
            dims=[0, 1],
            to_env=to_env,
            can_start=away_from(HOME_POINT),
            dynamics=dyn["planner_home"],
        ),
    ]


class _Recorder(gym.Wrapper):
    """Keeps every observation returned by ``reset``/``step`` (for per-skill rollout data)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.frames: list[dict[str, np.ndarray]] = []

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.frames = [obs]
        return obs, info

    def step(self, action: Any):
        out = self.env.step(action)
        self.frames.append(out[0])
        return out


# -- data ------------------------------------------------------------------------------------------------
def _demos(cfg: Config, rng: np.random.Generator, n: int, seed0: int) -> list[Episode]:
    env = StageTaskEnv(cfg.env)
    return [demonstrate(env, rng, seed=seed0 + i) for i in range(n)]


def _bc_episodes(cfg: Config, rng: np.random.Generator) -> list[Episode]:
    """Insertion demonstrations from around the nominal slot (where the transport DMP ends)."""
    env = StageTaskEnv(cfg.env)
    out = []
    demo_cfg = DemonstratorConfig(speed_range=(0.6, 1.0), pause_prob=0.0)
    for i in range(cfg.n_bc_demos):
        env.reset(seed=50_000 + i)
        g = NOMINAL_SLOT + rng.uniform(-0.1, 0.1, 2)
        state = {"gripper": g, "block": g, "slot": env.slot.copy(), "held": True}
        ep = demonstrate(env, rng, demo_cfg, stages=("insert",), options={"state": state})
        if len(ep) > 1:
            out.append(Episode({IMAGE_KEY: ep[IMAGE_KEY][:-1], "action": ep["action"][:-1, :2]}))
    return out


def _dmp_trajectories(cfg: Config, rng: np.random.Generator) -> list[np.ndarray]:
    env = StageTaskEnv(cfg.env)
    trajs = []
    for i in range(cfg.n_dmp_demos):
        ep = demonstrate(env, rng, DemonstratorConfig(pause_prob=0.0), seed=60_000 + i)
        st = ep[STATE_KEY][ep["stage"] == 1][:, :2]
        trajs.append(np.concatenate([st, [NOMINAL_SLOT]]))
    return trajs


def _skill_start(name: str, env: StageTaskEnv, rng: np.random.Generator, seed: int) -> dict[str, Any]:
    """A start state inside the skill's own domain (its rollouts train its dynamics)."""
    env.reset(seed=seed)
    s = env.get_state()
    if name == "planner_reach":
        return s
    if name in ("dmp_transport", "dmp_retreat") or (name == "planner_home" and rng.random() < 0.5):
        if name == "dmp_retreat" and rng.random() < 0.5:
            g = NOMINAL_SLOT + rng.uniform(-0.05, 0.05, 2)
        else:
            g = np.asarray(s["block"])
        return {**s, "gripper": g.tolist(), "block": g.tolist(), "held": True}
    if name == "cnn_insert":
        g = NOMINAL_SLOT + rng.uniform(-0.06, 0.06, 2)
        return {**s, "gripper": g.tolist(), "block": g.tolist(), "held": True}
    return s  # going home without the block


def _rollouts(skills: list[Skill], cfg: Config, rng: np.random.Generator) -> dict[str, list[np.ndarray]]:
    """Images of each skill's own rollouts, name -> list of (T_i, H, W, C)."""
    env = _Recorder(StageTaskEnv(cfg.env))
    out: dict[str, list[np.ndarray]] = {}
    for k, skill in enumerate(skills):
        seqs = []
        for i in range(cfg.insert_rollouts if skill.name == "cnn_insert" else cfg.rollouts_per_skill):
            seed = 70_000 + 1000 * k + i
            state = _skill_start(skill.name, env.unwrapped, rng, seed)  # type: ignore[arg-type]
            obs, _ = env.reset(seed=seed, options={"state": state})
            run_activation(skill, env, obs, np.random.default_rng(seed), cfg.composer.max_steps_per_activation)
            seqs.append(np.stack([f[IMAGE_KEY] for f in env.frames]))
        out[skill.name] = seqs
    return out


def _transitions(seqs: list[np.ndarray], stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z_t, z_{min(t+stride, T-1)}) pairs and the index of the next frame; the skill stays put after it ends."""
    s, s1, idx = [], [], []
    offset = 0
    for z in seqs:
        t = np.arange(len(z))
        nxt = np.minimum(t + stride, len(z) - 1)
        s.append(z[t])
        s1.append(z[nxt])
        idx.append(offset + nxt)
        offset += len(z)
    return np.concatenate(s), np.concatenate(s1), np.concatenate(idx)


# -- training ----------------------------------------------------------------------------------------------
def train_models(cfg: Config, models: Path, log: dict[str, Any]) -> dict[str, Any]:
    """Collect data and train every learned model; checkpoints go to ``models``; returns eval data."""
    rng = np.random.default_rng(cfg.data_seed)
    torch.manual_seed(cfg.data_seed)
    t0 = time.perf_counter()
    train_demos = _demos(cfg, rng, cfg.n_train_demos, 10_000)
    held_demos = _demos(cfg, rng, cfg.n_heldout_demos, 20_000)
    save_episodes(models.parent / "data" / "heldout_demos", held_demos)
    bc = _bc_episodes(cfg, rng)
    trajs = _dmp_trajectories(cfg, rng)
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
    skills = build_skills(models, cfg, with_dynamics=False)
    rollouts = _rollouts(skills, cfg, rng)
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
        s, s1, _ = _transitions(train_z, cfg.dynamics_stride)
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


# -- evaluation --------------------------------------------------------------------------------------------
def eval_cell(models: str, seeds: list[int], mode: str, cfg: Config) -> list[dict[str, Any]]:
    """Run composed episodes; ``mode`` is ``"composed"``, a skill name, or ``"a+b"`` for a sub-library."""
    torch.set_num_threads(1)
    m = Path(models)
    skills = build_skills(m, cfg)
    if not mode.startswith("composed"):
        names = mode.split("+")
        skills = [s for s in skills if s.name in names]
    vae = VAE.load(m / "vae")
    composer = Composer(skills, GoalScoreEstimator.load(m / "gse"), VAEStateEncoder(vae, IMAGE_KEY), cfg.composer)
    out = []
    for seed in seeds:
        t0 = time.perf_counter()
        trace = composer.run(StageTaskEnv(cfg.env), seed=seed)
        out.append(
            {
                "seed": seed,
                "success": trace.success,
                "activations": trace.n_activations,
                "chosen": [d.chosen for d in trace.decisions if d.outcome is not None],
                "stop_reason": trace.stop_reason,
                "seconds": time.perf_counter() - t0,
                "trace": trace if seed == seeds[0] and mode == "composed" else None,
            }
        )
    return out


def _success(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r["success"] for r in rows]
    acts = [r["activations"] for r in rows if r["success"]]
    return {
        **rate_with_interval(int(np.sum(ok)), len(ok)),
        "n_seeds": len(ok),
        "n_training_seeds": 1,  # one data seed trains every model
        "mean_activations": float(np.mean(acts)) if acts else None,
    }


def _dynamics_metrics(models: Path, dyn_eval: dict[str, Any], cfg: Config) -> dict[str, Any]:
    per, learned, copy = {}, [], []
    for name, d in dyn_eval.items():
        e = dynamics_error(
            MLPDynamics.load(models / "dynamics" / name), d["held_latents"], cfg.dynamics_stride, cfg.nstep, seed=1
        )
        per[name] = e
        learned.append(e["learned"])
        copy.append(e["copy_last"])
    return {
        "nstep_error": float(np.mean(learned)),
        "copy_last_error": float(np.mean(copy)),
        "n_steps": cfg.nstep,
        "stride_env_steps": cfg.dynamics_stride,
        "per_skill": per,
    }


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
    dyn = _dynamics_metrics(models, ev["dynamics"], cfg)
    plot_gse_traces(ev["gse"], ev["held_latent"], out_dir / f"{NAME}-gse.png")
    dyn_models = {n: MLPDynamics.load(models / "dynamics" / n) for n in ev["dynamics"]}
    plot_predictions(
        ev["vae"],
        dyn_models,
        {n: d["held_images"][0] for n, d in ev["dynamics"].items()},
        cfg.dynamics_stride,
        cfg.nstep,
        out_dir / f"{NAME}-dynamics.png",
    )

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
    composed = _success(composed_rows)
    composed["mean_episode_s"] = float(np.mean([r["seconds"] for r in composed_rows]))
    composed["sequences"] = _top_sequences(composed_rows)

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
        "single_skill": {n: _success(by_mode[n]) for n in SKILL_NAMES},
        "baselines": {"planner_dmp_sequence": _success(by_mode["planner_reach+dmp_transport"])},
        "random_walk": rw,
        "training": durations,
        "targets": {
            "gse_spearman_ge_0.9": gse["spearman_heldout"] >= 0.9,
            "composed_ge_0.95": composed["success_rate"] >= 0.95 and cfg.seeds >= 50,
            "singles_le_0.5": all(_success(by_mode[n])["success_rate"] <= 0.5 for n in SKILL_NAMES),
            "dynamics_below_copy_last": dyn["nstep_error"] < dyn["copy_last_error"],
        },
    }
    write_results(out_dir, NAME, results, config=dataclasses.asdict(cfg), seeds=split.to_json(),
                  durations=durations)
    return results


def _top_sequences(rows: list[dict[str, Any]], k: int = 3) -> list[dict[str, Any]]:
    counts: dict[str, int] = {}
    for r in rows:
        key = " > ".join(r["chosen"])
        counts[key] = counts.get(key, 0) + 1
    return [{"sequence": s, "count": c} for s, c in sorted(counts.items(), key=lambda x: -x[1])[:k]]


# -- random walk with learned models -----------------------------------------------------------------------
def random_walk_learned(cfg: RandomWalkLearnedConfig, seed: int = 0) -> dict[str, Any]:
    """Eq. 10 on the random walk with dynamics fitted to each controller's rollouts and a GSE fitted to
    demonstrations, beside the (noise-free and noisy) oracle models."""
    from skillweave.core import IdentityEncoder
    from skillweave.envs.random_walk import RandomWalkEnv
    from skillweave.scoring.oracle import ProgressOracle
    from skillweave.skills.random_walk import make_thesis_skills

    rng = np.random.default_rng(seed)
    n = cfg.n_states
    env = _Recorder(RandomWalkEnv(n))
    learned: dict[str, MLPDynamics] = {}
    for skill in make_thesis_skills(n):
        s, s1 = [], []
        for i in range(cfg.insert_rollouts if skill.name == "cnn_insert" else cfg.rollouts_per_skill):
            obs, _ = env.reset(seed=i, options={"start": int(rng.integers(1, n + 1))})
            run_activation(skill, env, obs, rng, 10 * n)
            seq = np.asarray(env.frames, dtype=np.float64)
            seq = np.concatenate([seq, seq[-1:]])  # one "stay" per activation: the per-step termination hazard
            s.append(seq[:-1])
            s1.append(seq[1:])
        # K=1: an MDN over the {0, +1} steps fell into a broad single-mode optimum in short training
        m = MLPDynamics(1, 32, n_mixtures=1, seed=seed)
        m.fit(
            np.concatenate(s)[:, None],
            np.concatenate(s1)[:, None],
            DynamicsTrainConfig(epochs=cfg.dynamics_epochs, seed=seed),
        )
        learned[skill.name] = m
    demos = []
    for i in range(cfg.n_demos):
        pos, seq = 1, [1]
        while pos < n + 1:
            pos = max(1, pos + (1 if rng.random() < cfg.demo_right_prob else -1))
            seq.append(pos)
        demos.append(Episode({"observation.state": np.asarray(seq, np.float64)[:, None]}, {"demo": i}))
    gse = GoalScoreEstimator(GSEConfig(feature_keys=("observation.state",), epochs=200, seed=seed))
    gse.fit(demos)
    states = np.arange(1, n + 2, dtype=np.float64)[:, None]
    rho = spearman(gse.score(states), states[:, 0])

    def evaluate(scorer_fn, dyn: dict[str, MLPDynamics] | None, noise: float) -> dict[str, Any]:
        acts, ok = [], []
        for k in range(cfg.seed_offset, cfg.seed_offset + cfg.seeds):
            skills = make_thesis_skills(n, noise if dyn is None else 0.0)
            if dyn is not None:
                for s in skills:
                    s.dynamics = dyn[s.name]
            comp = Composer(
                skills,
                scorer_fn(k),
                IdentityEncoder(),
                ComposerConfig(
                    horizon=cfg.horizon, n_samples=cfg.n_samples, max_activations=200, max_steps_per_activation=10 * n
                ),
            )
            tr = comp.run(RandomWalkEnv(n), seed=k)
            ok.append(tr.success)
            acts.append(tr.n_activations)
        return {
            "median_activations": float(np.median(acts)),
            "mean_activations": float(np.mean(acts)),
            **rate_with_interval(int(np.sum(ok)), len(ok)),
            "n_seeds": cfg.seeds,
            "n_training_seeds": 0 if dyn is None else 1,
        }

    return {
        "n_states": n,
        "gse_spearman_states": rho,
        "learned": evaluate(lambda k: gse, learned, 0.0),
        "oracle": evaluate(lambda k: ProgressOracle(1, n + 1), None, 0.0),
        f"oracle_noise_{cfg.oracle_noise}": evaluate(
            lambda k: ProgressOracle(1, n + 1, noise=cfg.oracle_noise, rng=np.random.default_rng([k, 1])),
            None,
            cfg.oracle_noise,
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
