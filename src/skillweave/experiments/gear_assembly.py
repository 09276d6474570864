"""§3.5.2 gear assembly: Tables 1-2, Fig 20 — MP, DMP and CNN skills on a MuJoCo Panda, composed by Eq. 10.

Pipeline (models are cached under ``out_dir/models`` keyed by a hash of the settings that shape them):
1. 50 scripted teleoperation-like full-task demonstrations (tray pick-up with its physical grasp offsets,
   straight move, visually corrected insert) + 5 more for the Goal Score Estimator.
2. VAEs on the head and wrist images and CNN pick/move/insert policies (BC + VAE loss, MDN over Δ joint
   targets; the insert's over the Δ grip site, ``Config.insert_action``) from the 50 demonstrations, trained
   in parallel cells; Table 1's deeper heads for the insert (optionally after a DAgger round, off by
   default). Planning state: [z_head, z_wrist, z_insert].
3. DMPs per sub-task from MP (OMPL RRT-Connect) trajectories.
4. Rollout collection (``dynamics.collect``): one episode per pick × move × insert sequence, with random
   applicable skills mixed in, so every skill is recorded from the states the other skills leave behind;
   per skill a ``RetrievalModel`` (recorded activations with their outcomes) and an ``InitiationModel``.
5. Per-camera GSEs (MDN) on the planning states of the 5 demonstrations; G is their mean (Eq. 10, Fig 20).
6. Evaluation on held-out seeds, per training seed: composed with a 3-skill lookahead and greedy (Eq. 10)
   side by side, the selection diagnostic, and (first training seed) Table 2 per method, Table 1, Fig 20.

Training seeds change every random choice of steps 1-5 (demonstration start states, network
initialisations, exploration). Design seeds (any choice may be tuned on them): start states 0-19 and
training seed 0. Evaluation seeds: ``eval_seed0`` + 0..trials-1, never used for a choice.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # rendering is headless; must precede any mujoco import

from skillweave.core.episode import STATE, Episode, image_key
from skillweave.core.results import SeedSplit, write_results
from skillweave.core.validation import InvalidInputError
from skillweave.sweep import SweepBackend, run_cells

NAME = "gear-assembly"
# models of one training seed that ``skillweave demo`` composes with (export_assets; see docs/gear-assembly.md)
ASSETS = Path(__file__).resolve().parents[1] / "assets" / NAME
METHODS = ("MP", "DMP", "CNN")
TASKS = ("pick", "move", "insert")
HEAD, WRIST = image_key("head"), image_key("wrist")
DELTA = "action.delta"
CART = "action.cartesian"  # Δ grip site (m) + gripper, derived from the Δ joint-target labels
INSERT_ACTIONS = ("joint", "cartesian")


@dataclass
class Config:
    """Settings of the reproduction (``--quick`` lowers the trials and leaves out Table 1's deep heads).

    Args:
        trials: evaluation trials per Table 2/Table 1 cell (seeds eval_seed0 + 0..trials-1).
        train_seed: the training seed of this configuration's models; train_seeds: those a run covers.
        lookahead / lookahead_samples / lookahead_discount: ``ComposerConfig.lookahead`` (skills), samples
            per inner level and the discount per activation inside the lookahead.
        explore_epsilon / explore_repeats: the rollout collection's chance of a random applicable skill per
            decision, and episodes per pick × move × insert sequence.
        selection_trials: evaluation seeds per training seed whose decisions are probed against true futures.
        n_demos / n_gse_demos: scripted CNN demonstrations / GSE demonstrations.
        n_dmp_refs: MP trajectories per sub-task the DMPs imitate.
        heads: encoder heads of the CNN insert for Table 1 (the first is used in Table 2).
        image_size: camera resolution.
        cnn_epochs / vae_epochs / gse_epochs: training epochs.
        gse_input_noise: ``GSEConfig.input_noise`` of the per-camera GSEs (smooths between the 5 demonstrations).
        horizon / n_samples: composer lookahead n and samples S.
        fault_cooldown: decisions a failed (FAILURE/VIOLATION) skill sits out; ``None``: the episode.
        tie_tolerance: ``ComposerConfig.tie_tolerance``; MP and DMP pick/move are equally reliable here and
            their predicted scores differ by less than the GSE resolves, so the listed order decides.
        dagger_rollouts: rollouts of the behaviour-cloned CNN insert whose visited states the scripted expert
            labels (one DAgger round); every insert head is then trained on demonstrations + these labels.
        demo_insert_noise: σ (m) of the perturbation executed in the insert demonstrations (labels clean).
        demo_hold_steps: steps the demonstrator holds the seated gear still at the end (GSE labels).
        cnn_min_log_scale: per CNN, the lower clamp of its MDN's log σ (``NeuralPolicyConfig.min_log_scale``).
            The insert's Cartesian descent step is near-discrete (0 or 4 mm); at the library's −6 the NLL
            rewards ever narrower components on it over fitting the visual alignment (CNN insert from 30
            post-move start states: 14/30 seated at −6, 30/30 at −2; with Δ joints 26/30 at either).
        insert_action: what the CNN insert heads output: ``"joint"`` (Δ joint targets + gripper, like pick
            and move) or ``"cartesian"`` (Δ grip site + gripper, mapped to joint targets by IK: the scripted
            insert's own action). Measured on the same 30 start states over training seeds 0-2: Δ joints
            26, 21, 27/30 seated; Δ grip site (log σ ≥ −2) 30, 30, 29/30.
    """

    trials: int = 20
    train_seed: int = 0
    train_seeds: tuple[int, ...] = (0, 1, 2)
    eval_seed0: int = 6000
    # start states looked at while designing (with training seed 0): 0-19, and 5000-5007 before 6000+ were
    # made the evaluation seeds
    design_seeds: tuple[int, ...] = (*range(20), *range(5000, 5008))
    lookahead: int = 3
    lookahead_samples: int = 5  # = RetrievalModel.k: every retrieved neighbour weighs the same at every level
    lookahead_discount: float = 0.9
    explore_epsilon: float = 0.15
    explore_repeats: int = 1
    selection_trials: int = 3
    n_demos: int = 50
    n_gse_demos: int = 5
    n_dmp_refs: int = 5
    heads: tuple[str, ...] = ("small", "resnet18", "resnet50")
    image_size: int = 64
    cnn_epochs: dict[str, int] = field(default_factory=lambda: {"pick": 8, "move": 10, "insert": 60})
    cnn_vae_weight: dict[str, float] = field(default_factory=lambda: {"pick": 0.5, "move": 0.5, "insert": 0.1})
    cnn_min_log_scale: dict[str, float] = field(default_factory=lambda: {"pick": -6.0, "move": -6.0, "insert": -2.0})
    cnn_frame_stride: dict[str, int] = field(default_factory=lambda: {"pick": 2, "move": 1, "insert": 1})
    head_epochs: dict[str, int] = field(default_factory=lambda: {"resnet18": 10, "resnet50": 6})
    resnet_width: int = 16
    vae_epochs: int = 8
    vae_frame_stride: int = 8
    gse_epochs: int = 150
    gse_input_noise: float = 0.3
    latent_dim: int = 8
    horizon: int = 10
    n_samples: int = 10  # a multiple of RetrievalModel.k: every retrieved neighbour weighs the same
    max_activations: int = 12
    fault_cooldown: int | None = None  # a skill that failed or was stopped is not re-selected in that episode
    tie_tolerance: float = 0.01  # E[G] closer than this to the best counts as a tie (first listed: MP, DMP, CNN)
    dagger_rollouts: int = 0  # measured, not adopted (docs/gear-assembly.md)
    dagger_seed0: int = 4000
    demo_insert_noise: float = 0.0015
    demo_hold_steps: int = 40
    insert_action: str = "cartesian"
    demo_seed0: int = 1000
    gse_seed0: int = 1100
    dyn_seed0: int = 2000
    dmp_seed0: int = 3000
    torch_threads: int = 1

    def seed(self, base: int, i: int = 0) -> int:
        """The i-th seed of a stream (``demo_seed0``, …) under this configuration's training seed."""
        return base + 100_000 * self.train_seed + i

    def eval_seeds(self) -> list[int]:
        return list(seed_split(self).evaluation)

    def __post_init__(self) -> None:
        if self.insert_action not in INSERT_ACTIONS:
            raise InvalidInputError(f"insert_action must be one of {INSERT_ACTIONS}, got {self.insert_action!r}")


def usable_heads(cfg: Config) -> tuple[str, ...]:
    """The Table 1 heads that fit the budget: deep heads need a narrow width, which needs
    ``NeuralPolicyConfig.encoder_kwargs``; at the default width 64 one epoch of ResNet-18 / -50 on the
    1.3k insert frames takes ≈ 280 s / ≈ 1170 s on one core (measured), far beyond the budget."""
    from skillweave.skills.neural import NeuralPolicyConfig

    narrow = "encoder_kwargs" in {f.name for f in dataclasses.fields(NeuralPolicyConfig)}
    return tuple(h for h in cfg.heads if h == "small" or narrow)


def _h(*parts: Any) -> str:
    return hashlib.sha1(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:10]


def model_paths(cfg: Config, root: Path) -> dict[str, Path]:
    """Where each trained artifact is cached: ``root/<name>-<hash of the settings that shape it>``.

    A hash covers the artifact's own settings and the hashes of its inputs, so changing e.g. the CNN
    epochs retrains the CNNs and what was learned from their rollouts, but reuses demonstrations and VAEs.
    """
    demo = _h("demos-v4", cfg.image_size, cfg.n_demos, cfg.n_gse_demos, cfg.demo_seed0, cfg.gse_seed0,
               cfg.demo_insert_noise, cfg.demo_hold_steps, *([cfg.train_seed] if cfg.train_seed else []))
    vae = _h(demo, cfg.latent_dim, cfg.vae_epochs, cfg.vae_frame_stride)
    cnn = {(t, hd): _h(demo, t, hd, cfg.cnn_epochs[t] if hd == "small" else cfg.head_epochs.get(hd),
                       cfg.cnn_frame_stride.get(t, 1), cfg.cnn_vae_weight[t], cfg.resnet_width,
                       # settings join the hash only where they differ from the original ones, so caches
                       # trained before they existed stay valid
                       *([cfg.insert_action] if t == "insert" and cfg.insert_action != "joint" else []),
                       *([cfg.cnn_min_log_scale[t]] if cfg.cnn_min_log_scale[t] != -6.0 else []))
           for t in TASKS for hd in (("small", *cfg.heads) if t == "insert" else ("small",))}
    bc_insert = cnn[("insert", "small")]  # the behaviour-cloned insert whose rollouts the expert relabels
    dagger = _h("dagger-v1", bc_insert, cfg.dagger_rollouts, cfg.dagger_seed0)
    if cfg.dagger_rollouts:
        cnn.update({("insert", hd): _h(v, dagger) for (t, hd), v in cnn.items() if t == "insert"})
    dmp = _h("dmp-v1", cfg.n_dmp_refs, cfg.dmp_seed0, *([cfg.train_seed] if cfg.train_seed else []))
    dyn = _h("explore-v1", vae, sorted(v for (t, hd), v in cnn.items() if hd == "small"), dmp,
             cfg.explore_epsilon, cfg.explore_repeats, cfg.dyn_seed0)
    gse = _h("planning-v3", vae, cnn[("insert", "small")], demo, cfg.gse_epochs, cfg.gse_input_noise)
    p = {"demos": root / f"demos-{demo}.npz"}
    p.update({f"vae_{c}": root / f"vae_{c}-{vae}" for c in ("head", "wrist")})
    p.update({f"cnn_{t}_{hd}": root / f"cnn_{t}_{hd}-{v}" for (t, hd), v in cnn.items()})
    p["cnn_insert_bc"] = root / f"cnn_insert_bc-{bc_insert}"
    p["dagger"] = root / f"dagger-{dagger}.npz"
    p.update({f"dmp_{t}": root / f"dmp_{t}-{dmp}" for t in TASKS})
    p["dynamics"] = root / f"activations-{dyn}"
    p["initiation"] = root / f"initiation-{dyn}.safetensors"
    p.update({n: root / f"{n}-{gse}" for n in ("gse_head", "gse_wrist")})
    return p


def seed_split(cfg: Config) -> SeedSplit:
    """Design start states (``cfg.design_seeds``) and the held-out ones this config evaluates on."""
    return SeedSplit(tuple(cfg.design_seeds), tuple(cfg.eval_seed0 + i for i in range(cfg.trials)),
                     note="a seed is the start state (reset seed) of a trial, the same for every method and training "
                     "seed; training seeds (models, demonstrations, exploration) are listed under 'training'")


def make_config(quick: bool, seeds: int | None) -> Config:
    # --quick: one training seed, fewer trials, no Table 1 deep heads (their training alone is ~10 min)
    cfg = Config(trials=8, heads=("small",), train_seeds=(0,), selection_trials=2) if quick else Config()
    if seeds is not None:
        cfg.trials = int(seeds)
    return cfg


# -- worker-side construction --------------------------------------------------------------------------
_CACHE: dict[str, Any] = {}


def _setup_threads(n: int) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", str(n))
    import torch

    torch.set_num_threads(n)


def _env(cfg: Config):
    from skillweave.envs.gear_assembly import GearAssemblyConfig, GearAssemblyEnv

    key = f"env{cfg.image_size}"
    if key not in _CACHE:
        _CACHE[key] = GearAssemblyEnv(GearAssemblyConfig(image_size=cfg.image_size, max_steps=1000))
    return _CACHE[key]


def _kin():
    from skillweave.skills.gear import GearKinematics, GearSkillConfig

    if "kin" not in _CACHE:
        _CACHE["kin"] = (GearKinematics(GearSkillConfig().planner), GearSkillConfig())
    return _CACHE["kin"]


LIBRARY = [f"{m}_{t}" for t in TASKS for m in METHODS]  # the nine skills, in the library's (tie-break) order
FRAME_KEYS = (HEAD, WRIST, STATE, DELTA)  # per-frame arrays of a recorded demonstration / DAgger rollout
# The CNN skills' action bounds: Δ joint targets (rad per tick) and the gripper command
CNN_ACTION_LOW = np.r_[np.full(7, -0.1), -1.0]
CNN_ACTION_HIGH = -CNN_ACTION_LOW
# The Cartesian insert's bounds: Δ grip site (m per tick; the scripted insert moves ≤ 4 mm + jitter) and gripper
CART_ACTION_LOW = np.r_[np.full(3, -0.01), -1.0]
CART_ACTION_HIGH = -CART_ACTION_LOW


def _cnn_action(pol: Any) -> tuple[Any, np.ndarray, np.ndarray]:
    """(to_env, low, high) of a CNN policy, by the action it was trained on (Δ joints or Δ grip site)."""
    from skillweave.skills.gear import cartesian_to_env, delta_to_env

    if pol.config.action_key == CART:
        return cartesian_to_env(_kin()[0]), CART_ACTION_LOW, CART_ACTION_HIGH
    return delta_to_env, CNN_ACTION_LOW, CNN_ACTION_HIGH


def _record(frames: list[dict[str, Any]], obs: dict[str, np.ndarray], action: np.ndarray, phase: str) -> None:
    q = np.asarray(obs[STATE][:7], np.float64)
    frames.append({HEAD: obs[HEAD], WRIST: obs[WRIST], STATE: obs[STATE].astype(np.float32),
                   DELTA: np.concatenate([action[:7] - q, action[7:]]).astype(np.float32), "phase": phase})


def _episode_start(seed: int, cfg: Config) -> tuple[Any, Any, Any, np.random.Generator, dict[str, np.ndarray]]:
    """A recording cell's set-up: threads, the cached env and kinematics, rng and first observation of ``seed``."""
    _setup_threads(cfg.torch_threads)
    env = _env(cfg)
    kin, scfg = _kin()
    return env, kin, scfg, np.random.default_rng(seed), env.reset(seed=seed)[0]


def _demo_cell(seed: int, cfg: Config) -> dict[str, Any]:
    """One scripted teleoperation-like full-task demonstration with images."""
    from skillweave.skills.gear import expert_insert_action, plan_subtask, seated, segments_to_actions
    from skillweave.skills.motion_planning import PlanningFailure

    env, kin, scfg, rng, obs = _episode_start(seed, cfg)
    frames: list[dict[str, Any]] = []
    ok = True
    try:
        for task in ("pick", "move"):
            acts = segments_to_actions(plan_subtask(kin, task, obs, scfg, use_planner=False))
            acts[:, :7] += rng.normal(0, 0.002, (len(acts), 7))  # the teleoperator's jitter
            for a in acts:
                _record(frames, obs, a, task)
                obs, *_ = env.step(a)
        for _ in range(45):
            if seated(obs):
                break
            # DART-style: the executed command is perturbed (σ = cfg.demo_insert_noise), the label is the
            # expert's clean correction from the state reached, so the demonstrations show recoveries
            label = expert_insert_action(kin, obs, scfg, rng, noise=0.0)
            a = expert_insert_action(kin, obs, scfg, rng, noise=cfg.demo_insert_noise)
            _record(frames, obs, label, "insert")
            obs, *_ = env.step(a)
    except PlanningFailure:
        ok = False
    # The demonstrator holds the seated gear still for a while (phase "seated": not a BC target, but the
    # GSE's progress labels then rise through the insertion and saturate only once the gear is seated).
    hold = cfg.demo_hold_steps if ok and seated(obs) else 0
    for _ in range(hold):
        a = np.concatenate([obs[STATE][:7], [1.0]])
        _record(frames, obs, a, "seated")
        obs, *_ = env.step(a)
    # the last frame: the final state, holding still
    _record(frames, obs, np.concatenate([obs[STATE][:7], [1.0]]), "seated" if hold else "insert")
    return _recording(frames, bool(ok and env.inserted()), seed)


def _dagger_cell(seed: int, policy: str, cfg: Config) -> dict[str, Any]:
    """One DAgger rollout: MP pick and move, then the CNN insert ``policy`` acts while the expert labels."""
    from skillweave.compose.composer import run_activation
    from skillweave.skills.gear import MPSkill, cnn_initiation, expert_insert_action, seated
    from skillweave.skills.neural import NeuralPolicy

    env, kin, scfg, rng, obs = _episode_start(seed, cfg)
    frames: list[dict[str, Any]] = []
    for task in ("pick", "move"):
        sk = MPSkill(f"MP_{task}", task, kin, scfg)
        if not sk.can_start(obs):
            break
        obs, *_ = run_activation(sk, env, obs, rng, 300)
    if cnn_initiation("insert", scfg)(obs):
        pol = NeuralPolicy.load(policy)
        to_env, low, high = _cnn_action(pol)
        for _ in range(50):  # the CNN insert's step cap
            if seated(obs):
                break
            _record(frames, obs, expert_insert_action(kin, obs, scfg, rng, noise=0.0), "insert")
            a = pol.act(obs[WRIST], np.asarray(obs[STATE], np.float64)[None], rng=rng)
            obs, *_ = env.step(to_env(np.clip(np.asarray(a, np.float64), low, high), obs))
    if not frames:  # no usable start (pick/move failed): an empty record keeps the cell's layout
        _record(frames, obs, np.concatenate([obs[STATE][:7], [1.0]]), "none")
    return _recording(frames, bool(seated(obs)), seed)


def _recording(frames: list[dict[str, Any]], success: bool, seed: int) -> dict[str, Any]:
    """Stack recorded frames into the arrays :func:`_load_rollouts` reads back."""
    out: dict[str, Any] = {k: np.stack([f[k] for f in frames]) for k in FRAME_KEYS}
    out["phase"] = np.array([f["phase"] for f in frames])
    out["success"] = success
    out["seed"] = seed
    return out


def _mp_reference_cell(seed: int, cfg: Config) -> dict[str, Any]:
    """MP trajectories of the three sub-tasks on one seed (for DMP imitation)."""
    _setup_threads(cfg.torch_threads)
    from skillweave.compose.composer import run_activation
    from skillweave.skills.gear import MPSkill, mp_reference

    env = _env(cfg)
    kin, scfg = _kin()
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {}
    for task in TASKS:
        try:
            out[task] = mp_reference(kin, task, obs, scfg)
        except Exception:
            return out
        sk = MPSkill(f"mp_{task}", task, kin, scfg)
        obs, *_ = run_activation(sk, env, obs, rng, 300)
    return out


class GearStateEncoder:
    """Planning state [z_head, z_wrist, z_insert]: two VAE latents and the insert policy's own latent.

    z_insert is the CNN insert policy's VAE latent of the wrist image (thesis §3.4.2: the GSE "operates
    on the latent space of the particular policy"); it resolves the last millimetres of the insertion,
    which the whole-task VAEs blur (their GSE saturates before the gear is seated).
    """

    def __init__(self, vae_head, vae_wrist, insert_policy) -> None:
        self.vae_head, self.vae_wrist, self.insert_policy = vae_head, vae_wrist, insert_policy

    def encode(self, observation: Any) -> np.ndarray:
        return self.encode_frames(observation[HEAD][None], observation[WRIST][None])[0].astype(np.float64)

    def encode_frames(self, head: np.ndarray, wrist: np.ndarray) -> np.ndarray:
        return np.concatenate([self.vae_head.encode(head), self.vae_wrist.encode(wrist),
                               self.insert_policy.encode(wrist)], 1)

    def head_slice(self) -> slice:
        return slice(0, self.vae_head.latent_dim)

    def wrist_slice(self) -> slice:
        return slice(self.vae_head.latent_dim, None)


def _load_models(models: Path, cfg: Config, heads: tuple[str, ...]) -> dict[str, Any]:
    P = model_paths(cfg, Path(models))
    key = (f"models:{models}:{heads}:{P['dynamics'].name}:{P['gse_wrist'].name}:{P['gse_wrist'].exists()}:"
           f"{P['initiation'].exists()}")
    if key in _CACHE:
        return _CACHE[key]
    from safetensors.numpy import load_file

    from skillweave.representation.vae import VAE
    from skillweave.scoring.adapters import ViewEnsembleScorer
    from skillweave.scoring.gse import GoalScoreEstimator
    from skillweave.skills.dmp import DMPModel
    from skillweave.skills.neural import NeuralPolicy

    m: dict[str, Any] = {
        "cnn": {t: NeuralPolicy.load(P[f"cnn_{t}_small"]) for t in TASKS},
        "cnn_heads": {h: NeuralPolicy.load(P[f"cnn_insert_{h}"]) for h in heads if P[f"cnn_insert_{h}"].exists()},
        "dmp": {t: DMPModel.load(P[f"dmp_{t}"]) for t in TASKS},
    }
    m["encoder"] = GearStateEncoder(VAE.load(P["vae_head"]), VAE.load(P["vae_wrist"]), m["cnn"]["insert"])
    if P["gse_head"].exists() and P["gse_wrist"].exists():
        enc: GearStateEncoder = m["encoder"]
        m["gse_views"] = {"head": GoalScoreEstimator.load(P["gse_head"]),
                          "wrist": GoalScoreEstimator.load(P["gse_wrist"])}
        m["gse"] = ViewEnsembleScorer([(m["gse_views"]["head"], enc.head_slice()),
                                       (m["gse_views"]["wrist"], enc.wrist_slice())])
    if P["initiation"].exists():
        from skillweave.dynamics.activations import load_activation_log
        from skillweave.dynamics.initiation import InitiationData, InitiationModel
        from skillweave.dynamics.retrieval import RetrievalModel

        m["dynamics"] = {n: RetrievalModel(a, cfg.horizon) for n, a in load_activation_log(P["dynamics"]).items()}
        arr = load_file(str(P["initiation"]))
        m["initiation"] = InitiationModel(InitiationData(arr["states"], arr["applicable"].astype(bool), LIBRARY))
    _CACHE[key] = m
    return m


def _library(models: Path, cfg: Config, insert_head: str = "small", with_dynamics: bool = True) -> dict[str, Any]:
    """All nine skills (MP/DMP/CNN × pick/move/insert), shielded, keyed by name."""
    from skillweave.compose.shield import SafetyShield, ShieldConfig
    from skillweave.skills.gear import (
        DMPGearSkill,
        MPSkill,
        cnn_initiation,
        cnn_termination,
    )
    from skillweave.skills.neural import NeuralSkill

    env = _env(cfg)
    kin, scfg = _kin()
    m = _load_models(models, cfg, cfg.heads)
    dyn = m.get("dynamics", {}) if with_dynamics else {}
    shield = ShieldConfig(tuple(env.joint_low), tuple(env.joint_high),
                          (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61), dt=1.0 / env.config.control_hz)
    lib: dict[str, Any] = {}
    caps = {"pick": 150, "move": 90, "insert": 50}
    for t in TASKS:
        lib[f"MP_{t}"] = MPSkill(f"MP_{t}", t, kin, scfg, dynamics=dyn.get(f"MP_{t}"))
        lib[f"DMP_{t}"] = DMPGearSkill(f"DMP_{t}", t, kin, scfg, m["dmp"][t], dynamics=dyn.get(f"DMP_{t}"))
        pol = m["cnn_heads"].get(insert_head, m["cnn"][t]) if t == "insert" else m["cnn"][t]
        to_env, low, high = _cnn_action(pol)
        lib[f"CNN_{t}"] = NeuralSkill(f"CNN_{t}", pol, action_low=low, action_high=high,
                                      to_env=to_env, can_start=cnn_initiation(t, scfg),
                                      termination=cnn_termination(t, scfg), max_steps=caps[t],
                                      dynamics=dyn.get(f"CNN_{t}"))
    return {n: SafetyShield(s, shield, lambda o: np.asarray(o[STATE][:7], np.float64)) for n, s in lib.items()}


def _start(env, seed: int, task: str, lib: dict[str, Any]) -> tuple[dict[str, np.ndarray], bool]:
    """Start state of a sub-task trial: reset, then MP pick (and MP move) for later sub-tasks."""
    from skillweave.compose.composer import run_activation

    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for prev in TASKS[: TASKS.index(task)]:
        sk = lib[f"MP_{prev}"]
        if not sk.can_start(obs):
            return obs, False
        obs, *_ = run_activation(sk, env, obs, rng, 300)
    return obs, True


def _composer(lib: dict[str, Any], m: dict[str, Any], cfg: Config, lookahead: int):
    from skillweave.compose import Composer, ComposerConfig

    return Composer(list(lib.values()), m["gse"], m["encoder"],
                    ComposerConfig(horizon=cfg.horizon, n_samples=cfg.n_samples, max_activations=cfg.max_activations,
                                   max_steps_per_activation=200, no_applicable="stop",
                                   fault_cooldown=cfg.fault_cooldown, tie_tolerance=cfg.tie_tolerance,
                                   lookahead=lookahead, lookahead_samples=cfg.lookahead_samples,
                                   lookahead_discount=cfg.lookahead_discount),
                    initiation=m["initiation"])


def _explore_cell(seq: tuple[str, ...], seed: int, models: str, cfg: Config) -> tuple[dict[str, Any], Any]:
    """One rollout-collection episode following ``seq`` with random applicable skills mixed in."""
    _setup_threads(cfg.torch_threads)
    from skillweave.dynamics.collect import ExplorationSchedule, collect_activations

    lib = _library(Path(models), cfg, with_dynamics=False)
    enc = _load_models(Path(models), cfg, cfg.heads)["encoder"]
    sched = ExplorationSchedule(epsilon=cfg.explore_epsilon, max_activations=cfg.max_activations // 2,
                                sequences=(tuple(seq),))
    return collect_activations(_env(cfg), [lib[n] for n in LIBRARY], enc, [seed], sched, max_steps_per_activation=200)


def _trial_cell(kind: str, method: str, task: str, seed: int, models: str, cfg: Config,
                insert_head: str = "small", record: bool = False, lookahead: int = 1) -> dict[str, Any]:
    """One evaluation trial. kind: 'subtask' | 'full' | 'composed' | 'selection' (decisions vs true futures)."""
    _setup_threads(cfg.torch_threads)
    from skillweave.compose.composer import run_activation
    from skillweave.skills.gear import subtask_success

    env = _env(cfg)
    lib = _library(Path(models), cfg, insert_head, with_dynamics=kind in ("composed", "selection"))
    rng = np.random.default_rng(10_000 + seed)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"kind": kind, "method": method, "task": task, "seed": seed, "insert_head": insert_head,
                           "train_seed": cfg.train_seed, "lookahead": lookahead}
    frames: list[tuple[np.ndarray, np.ndarray]] = []
    if kind == "subtask":
        obs, ok = _start(env, seed, task, lib)
        sk = lib[f"{method}_{task}"]
        if not ok or not sk.can_start(obs):
            out.update(success=False, status="not applicable", steps=0)
        else:
            obs, *_ = run_activation(sk, env, obs, rng, 200)
            res = sk.result()
            out.update(success=subtask_success(task, obs), status=res.status.value, steps=res.steps,
                       message=res.message)
        out["grasp_offset_mm"] = (env.grasp_offset() * 1000).tolist()
    elif kind == "full":
        obs, _ = env.reset(seed=seed)
        seq, status = [], []
        for t in TASKS:
            sk = lib[f"{method}_{t}"]
            if not sk.can_start(obs):
                status.append(f"{t}: not applicable")
                break
            obs, *_ = run_activation(sk, env, obs, rng, 200)
            seq.append(sk.name)
            status.append(sk.result().status.value)
        out.update(success=bool(env.inserted()), sequence=seq, status=status)
    elif kind == "composed":
        composer = _composer(lib, _load_models(Path(models), cfg, cfg.heads), cfg, lookahead)
        wrapped = _FrameRecorder(env, frames) if record else env
        trace = composer.run(wrapped, seed=seed)
        out.update(success=bool(trace.success), sequence=[d.chosen for d in trace.decisions if d.chosen],
                   faults=trace.faults, stop_reason=trace.stop_reason,
                   scores=[d.scores for d in trace.decisions],
                   decide_ms=[d.decide_ms for d in trace.decisions])
        if record:
            out["frames_head"] = np.stack([h for h, _ in frames])
            out["frames_wrist"] = np.stack([w for _, w in frames])
            out["trace"] = trace.to_dict()
    elif kind == "selection":
        from skillweave.compose.diagnostics import selection_report

        rep = selection_report(_composer(lib, _load_models(Path(models), cfg, cfg.heads), cfg, lookahead), env, [seed])
        out.update(success=rep.successes == 1, agreements=rep.agreements, decisions=rep.decisions,
                   per_skill={n: c.summary() for n, c in rep.per_skill.items()}, disagreements=rep.disagreements)
    out["wall_s"] = time.perf_counter() - t0
    return out


class _FrameRecorder:
    """Gymnasium-style pass-through that keeps the camera frames of every step."""

    def __init__(self, env, frames: list) -> None:
        self.env, self.frames = env, frames
        self.unwrapped = env

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        self.frames.append((obs[HEAD], obs[WRIST]))
        return obs, info

    def step(self, a):
        r = self.env.step(a)
        self.frames.append((r[0][HEAD], r[0][WRIST]))
        return r


# -- training -------------------------------------------------------------------------------------------
def _episodes(demos: list[dict[str, Any]], phase: str | None, stride: int = 1) -> list[Episode]:
    """The frames of each demonstration in ``phase`` (every ``stride``-th one) as episodes."""
    eps = []
    for d in demos:
        sel = np.ones(len(d[STATE]), bool) if phase is None else d["phase"] == phase
        sel &= np.arange(len(sel)) % stride == 0
        if sel.sum() < 2:
            continue
        eps.append(Episode({k: d[k][sel] for k in FRAME_KEYS}, {"seed": d["seed"]}))
    return eps


def _load_rollouts(path: Path) -> list[dict[str, Any]]:
    """Demonstrations / DAgger rollouts saved by :func:`_train` (plain arrays, no pickles)."""
    z = np.load(path, allow_pickle=False)
    return [{k: z[f"{i}/{k}"] for k in (*FRAME_KEYS, "phase", "success", "seed")}
            for i in range(int(z["n"]))]


def _fit_cell(kind: str, out: str, cfg: Config, models: str, task: str = "", head: str = "small") -> str:
    """Train one artifact from the cached demonstrations (a VAE, or a CNN policy) and save it to ``P[out]``."""
    _setup_threads(cfg.torch_threads)
    from skillweave.representation.vae import VAE, VAEConfig
    from skillweave.skills.neural import NeuralPolicy, NeuralPolicyConfig

    P = model_paths(cfg, Path(models))
    demos = _load_rollouts(P["demos"])
    if kind == "vae":
        key = HEAD if out == "vae_head" else WRIST
        imgs = np.concatenate([x[key] for x in demos])[:: cfg.vae_frame_stride]
        vae = VAE(VAEConfig(latent_dim=cfg.latent_dim, epochs=cfg.vae_epochs, beta=0.5, seed=cfg.train_seed))
        vae.fit(imgs)
        vae.save(P[out])
        return out
    eps = _episodes(demos[: cfg.n_demos], task, cfg.cnn_frame_stride.get(task, 1))
    if task == "insert" and out != "cnn_insert_bc" and cfg.dagger_rollouts:
        eps += _episodes(_load_rollouts(P["dagger"]), "insert")
    action_key = DELTA
    if task == "insert" and cfg.insert_action == "cartesian":
        from skillweave.skills.gear import cartesian_labels

        kin, _ = _kin()
        eps = [Episode({**{k: e[k] for k in FRAME_KEYS}, CART: cartesian_labels(kin, e[STATE], e[DELTA])}, e.metadata)
               for e in eps]
        action_key = CART
    epochs = cfg.cnn_epochs[task] if head == "small" else cfg.head_epochs.get(head, cfg.cnn_epochs[task])
    extra = {"encoder_kwargs": {"width": cfg.resnet_width}} if head != "small" else {}
    pol = NeuralPolicy(NeuralPolicyConfig(image_key=WRIST if task == "insert" else HEAD, action_key=action_key,
                                          state_key=STATE, encoder=head, epochs=epochs, n_mixtures=5,
                                          latent_dim=16, vae_weight=cfg.cnn_vae_weight[task],
                                          min_log_scale=cfg.cnn_min_log_scale[task], seed=cfg.train_seed, **extra))
    pol.fit(eps)
    pol.save(P[out])
    return out


def _train(cfg: Config, models: Path, backend: SweepBackend, log: dict[str, Any]) -> None:
    import torch

    from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig
    from skillweave.skills.dmp import DMPConfig, DMPModel

    torch.set_num_threads(cfg.torch_threads)
    models.mkdir(parents=True, exist_ok=True)
    P = model_paths(cfg, models)
    t0 = time.perf_counter()
    demo_file = P["demos"]
    if demo_file.exists():
        demos = _load_rollouts(demo_file)
    else:
        seeds = [cfg.seed(cfg.demo_seed0, i) for i in range(cfg.n_demos)]
        seeds += [cfg.seed(cfg.gse_seed0, i) for i in range(cfg.n_gse_demos)]
        demos = run_cells(_demo_cell, [{"seed": s, "cfg": cfg} for s in seeds], backend, desc="demonstrations")
        flat = {f"{i}/{k}": np.asarray(v) for i, d in enumerate(demos) for k, v in d.items()}
        np.savez_compressed(demo_file, n=len(demos), **flat)
    bc, gse_demos = demos[: cfg.n_demos], demos[cfg.n_demos :]
    log["demos"] = {"n": len(bc), "success": float(np.mean([bool(d["success"]) for d in bc])),
                    "gse_success": float(np.mean([bool(d["success"]) for d in gse_demos])),
                    "frames": int(sum(len(d[STATE]) for d in bc))}
    log["durations"]["demonstrations_s"] = time.perf_counter() - t0

    # The two VAEs and the behaviour-cloned CNNs need only the demonstrations: one batch of parallel cells.
    t0 = time.perf_counter()
    bc_insert = "cnn_insert_bc" if cfg.dagger_rollouts else "cnn_insert_small"
    # the longest cell first (the insert CNN takes ~4x the gradient steps of any other), so the pool does
    # not start it last and wait on it alone
    jobs = [{"kind": "cnn", "task": "insert", "head": "small", "out": bc_insert}]
    jobs += [{"kind": "cnn", "task": t, "head": "small", "out": f"cnn_{t}_small"} for t in ("move", "pick")]
    jobs += [{"kind": "vae", "out": f"vae_{cam}"} for cam in ("head", "wrist")]
    todo = [{**j, "cfg": cfg, "models": str(models)} for j in jobs if not P[j["out"]].exists()]
    if todo:
        run_cells(_fit_cell, todo, backend, desc="training VAEs and CNN policies")
    if cfg.dagger_rollouts:
        # One DAgger round (Ross et al. 2011): the BC insert runs from fresh post-move states, the scripted
        # expert labels every state it visits, and the insert heads train on demonstrations + those labels.
        if not P["dagger"].exists():
            cells = [{"seed": cfg.seed(cfg.dagger_seed0, i), "policy": str(P["cnn_insert_bc"]), "cfg": cfg}
                     for i in range(cfg.dagger_rollouts)]
            rolls = run_cells(_dagger_cell, cells, backend, desc="DAgger: expert labels on CNN insert rollouts")
            flat = {f"{i}/{k}": np.asarray(v) for i, r in enumerate(rolls) for k, v in r.items()}
            np.savez_compressed(P["dagger"], n=len(rolls), **flat)
        rolls = _load_rollouts(P["dagger"])
        log["dagger"] = {"rollouts": len(rolls), "frames": int(sum(len(r[STATE]) for r in rolls)),
                         "bc_insert_success": float(np.mean([bool(r["success"]) for r in rolls]))}
    # Table 1's deeper heads, and the small head too once it trains on the DAgger labels
    # Table 1 compares heads on the first training seed only: the deep heads of every seed would double the run
    deep = [h for h in usable_heads(cfg) if h != "small"] if cfg.train_seed == cfg.train_seeds[0] else []
    heads = ["small"] * bool(cfg.dagger_rollouts) + deep
    todo = [{"kind": "cnn", "task": "insert", "head": h, "out": f"cnn_insert_{h}", "cfg": cfg, "models": str(models)}
            for h in heads if not P[f"cnn_insert_{h}"].exists()]
    if todo:
        run_cells(_fit_cell, todo, backend, desc="training CNN insert heads")
    log["durations"]["cnn_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if not all(P[f"dmp_{t}"].exists() for t in TASKS):
        refs = run_cells(_mp_reference_cell,
                         [{"seed": cfg.seed(cfg.dmp_seed0, i), "cfg": cfg} for i in range(cfg.n_dmp_refs)],
                         backend, desc="MP references for DMPs")
        for t in TASKS:
            trajs = [r[t] for r in refs if t in r]
            T = int(np.median([len(x) for x in trajs]))
            dmp = DMPModel(7, DMPConfig(execution_time=(T - 1) * 0.05, dt=0.05, n_weights_per_dim=15))
            dmp.fit(trajs)
            dmp.save(P[f"dmp_{t}"])
    log["durations"]["dmp_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    if not P["initiation"].exists():
        from safetensors.numpy import save_file

        from skillweave.dynamics.activations import Activations, save_activation_log

        seqs = [(f"{a}_pick", f"{b}_move", f"{c}_insert") for a in METHODS for b in METHODS for c in METHODS]
        cells = [{"seq": q, "seed": cfg.seed(cfg.dyn_seed0, r * len(seqs) + i), "models": str(models), "cfg": cfg}
                 for r in range(cfg.explore_repeats) for i, q in enumerate(seqs)]
        parts = run_cells(_explore_cell, cells, backend, desc="rollout collection")
        names = sorted({n for acts, _ in parts for n in acts})
        save_activation_log({n: Activations.concat([a[n] for a, _ in parts if n in a]) for n in names}, P["dynamics"])
        flags = np.concatenate([d.applicable for _, d in parts]).astype(np.uint8)
        save_file({"states": np.concatenate([d.states for _, d in parts]), "applicable": flags}, str(P["initiation"]))
        _CACHE.clear()
    from skillweave.dynamics.activations import load_activation_log

    log["dynamics_rollouts"] = {n: {"activations": len(a), "failure": a.failure_rate()}
                                for n, a in load_activation_log(P["dynamics"]).items()}
    log["durations"]["dynamics_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    m = _load_models(models, cfg, cfg.heads)
    enc = m["encoder"]
    gse_eps = [Episode({"latent": enc.encode_frames(d[HEAD], d[WRIST])}) for d in gse_demos]
    for name, sl in (("gse_head", enc.head_slice()), ("gse_wrist", enc.wrist_slice())):
        d = P[name]
        if d.exists():
            continue
        eps = [Episode({"latent": e["latent"][:, sl]}) for e in gse_eps]
        g = GoalScoreEstimator(GSEConfig(feature_keys=("latent",), epochs=cfg.gse_epochs, n_mixtures=24,
                                         batch_size=120, input_noise=cfg.gse_input_noise, seed=cfg.train_seed))
        g.fit(eps, progress=backend.progress)
        g.save(d)
    _CACHE.clear()
    log["durations"]["gse_s"] = time.perf_counter() - t0


# -- the experiment ---------------------------------------------------------------------------------------
def run(config: Config, out_dir: Path, backend: SweepBackend) -> dict[str, Any]:
    from skillweave.core.results import wilson_interval

    out_dir = Path(out_dir)
    models = out_dir / "models"
    models.mkdir(parents=True, exist_ok=True)
    log: dict[str, Any] = {"durations": {}, "per_training_seed": {}}
    t_all = time.perf_counter()
    cfgs = [dataclasses.replace(config, train_seed=ts) for ts in config.train_seeds]
    for c in cfgs:
        log["per_training_seed"][c.train_seed] = sub = {"durations": {}}
        _train(c, models, backend, sub)
    c0 = cfgs[0]

    t0 = time.perf_counter()
    seeds = config.eval_seeds()
    cells: list[dict[str, Any]] = []
    for meth in METHODS:  # Table 2's per-method rows: the first training seed
        for t in TASKS:
            cells += [{"kind": "subtask", "method": meth, "task": t, "seed": s, "cfg": c0} for s in seeds]
        cells += [{"kind": "full", "method": meth, "task": "full", "seed": s, "cfg": c0} for s in seeds]
    for c in cfgs:  # composed, with the lookahead and greedy (Eq. 10) on the same seeds, and the diagnostic
        cells += [{"kind": "composed", "method": "composed", "task": "full", "seed": s, "cfg": c,
                   "lookahead": la, "record": c is c0 and la > 1}
                  for la in sorted({config.lookahead, 1}) for s in seeds]
        cells += [{"kind": "selection", "method": "composed", "task": "full", "seed": s, "cfg": c,
                   "lookahead": config.lookahead} for s in seeds[: config.selection_trials]]
    heads = usable_heads(config)
    for h in heads[1:]:
        cells += [{"kind": "subtask", "method": "CNN", "task": "insert", "seed": s, "insert_head": h, "cfg": c0}
                  for s in seeds]
        cells += [{"kind": "composed", "method": "composed", "task": "full", "seed": s, "insert_head": h,
                   "cfg": c0, "lookahead": config.lookahead} for s in seeds]
    for c in cells:
        c["models"] = str(models)
    res = run_cells(_trial_cell, cells, backend, desc="evaluation trials")
    log["durations"]["evaluation_s"] = time.perf_counter() - t0

    def frac(rows):
        return float(np.mean([r["success"] for r in rows])) if rows else None

    def rows(kind: str, **match: Any) -> list[dict[str, Any]]:
        return [r for r in res if r["kind"] == kind and all(r[k] == v for k, v in match.items())]

    main = [r for r in res if r["insert_head"] == "small" and r["train_seed"] == c0.train_seed]
    table2: dict[str, dict[str, float | None]] = {}
    for meth in METHODS:
        table2[meth] = {t: frac([r for r in main if r["kind"] == "subtask" and r["method"] == meth and r["task"] == t])
                        for t in TASKS}
        table2[meth]["full"] = frac([r for r in main if r["kind"] == "full" and r["method"] == meth])
    robustness: dict[str, Any] = {"training_seeds": list(config.train_seeds), "composed_full": [],
                                  "greedy_full": [], "wilson95_per_seed": []}
    for key, la in (("composed", config.lookahead), ("composed_greedy", 1)):
        comp = rows("composed", insert_head="small", lookahead=la)
        k = sum(bool(r["success"]) for r in comp)
        table2[key] = {"full": frac(comp), "wilson95": list(wilson_interval(k, len(comp))), "trials": len(comp)}
        for t in TASKS:  # a composed run succeeds at a sub-task when it gets past it
            table2[key][t] = frac([{"success": r["success"] or _reached(r, t)} for r in comp])
    for c in cfgs:
        la = rows("composed", insert_head="small", lookahead=config.lookahead, train_seed=c.train_seed)
        robustness["composed_full"].append(frac(la))
        robustness["greedy_full"].append(frac(rows("composed", insert_head="small", lookahead=1,
                                                   train_seed=c.train_seed)))
        robustness["wilson95_per_seed"].append(list(wilson_interval(sum(r["success"] for r in la), len(la))))
    robustness["wilson95"] = table2["composed"]["wilson95"]
    sel = rows("selection")
    n_dec = sum(r["decisions"] for r in sel)
    calib: dict[str, dict[str, Any]] = {}
    for r in sel:
        for n, c in r["per_skill"].items():
            acc = calib.setdefault(n, {"probes": 0, "predicted_failure": [], "observed_failure": [],
                                       "end_error": [], "copy_last_error": []})
            acc["probes"] += c["probes"]
            for f in ("predicted_failure", "observed_failure", "end_error", "copy_last_error"):
                if c[f] is not None:
                    acc[f] += [c[f]] * c["probes"]
    selection = {
        "decision_agreement": sum(r["agreements"] for r in sel) / n_dec if n_dec else None,
        "decisions": n_dec,
        "per_training_seed": {c.train_seed: _agreement(rows("selection", train_seed=c.train_seed)) for c in cfgs},
        "per_skill": {n: {k: (float(np.mean(v)) if v else None) if isinstance(v, list) else v for k, v in a.items()}
                      for n, a in calib.items()},
        "disagreements": [d for r in sel for d in r["disagreements"]][:20],
    }
    table1: dict[str, Any] = {}
    for h in config.heads:
        if h not in heads:
            table1[h] = {"insert": None, "full": None,
                         "skipped": "needs NeuralPolicyConfig.encoder_kwargs (narrow ResNet) to fit the budget"}
            continue
        hr = [r for r in res if r["insert_head"] == h and r["train_seed"] == c0.train_seed]
        table1[h] = {"insert": frac([r for r in hr if r["kind"] == "subtask" and r["method"] == "CNN"
                                     and r["task"] == "insert"]),
                     "full": frac([r for r in hr if r["kind"] == "composed" and r["lookahead"] == config.lookahead])}
    # Table 2's "*": trials the safety shield stopped, per method and sub-task
    violations: dict[str, dict[str, int]] = {}
    for r in main:
        st = r.get("status")
        if st == "violation" or (isinstance(st, list) and "violation" in st):
            violations.setdefault(r["method"], {}).setdefault(r["task"], 0)
            violations[r["method"]][r["task"]] += 1
    comp = rows("composed", insert_head="small", lookahead=config.lookahead)
    sequences = [r["sequence"] for r in comp]
    expected = ["MP_pick", "MP_move", "CNN_insert"]
    results = {
        "table2": table2,
        "table1": table1,
        "robustness": robustness,
        "selection": selection,
        "composed_sequences": sequences,
        "composed_faults": [r["faults"] for r in comp],
        "sequence_starts_pick_move_cnn_insert": float(np.mean(
            [len(s) >= 3 and s[0].endswith("_pick") and s[1].endswith("_move") and s[2] == "CNN_insert"
             for s in sequences])) if sequences else None,
        "sequence_starts_mp_mp_cnn": float(np.mean([s[:3] == expected for s in sequences])) if sequences else None,
        "decide_ms_median": float(np.median([t for r in comp for t in r["decide_ms"]])) if comp else None,
        "safety_violations": violations,
        "trials": [{k: v for k, v in r.items() if not isinstance(v, np.ndarray) and k != "scores"} for r in res],
        "training": log,
        "targets": {
            "composed_full>=0.9_every_training_seed": all((v or 0) >= 0.9 for v in robustness["composed_full"]),
            "decision_agreement>=0.9": (selection["decision_agreement"] or 0) >= 0.9,
            "MP_insert<=0.3": (table2["MP"]["insert"] or 0) <= 0.3,
            "DMP_insert<=0.3": (table2["DMP"]["insert"] or 0) <= 0.3,
        },
    }
    rec = next((r for r in comp if "frames_head" in r and r["success"]), None) or next(
        (r for r in comp if "frames_head" in r), None)
    if rec is not None:
        results["fig20"] = _fig20(rec, models, c0, out_dir)
        results["video"] = write_run_video(rec, out_dir / f"{NAME}_composed.mp4")
        (out_dir / f"{NAME}-trace.json").write_text(json.dumps(rec["trace"], indent=1))
    log["durations"]["total_s"] = time.perf_counter() - t_all
    write_results(out_dir, NAME, results, config=config,
                  seeds={**seed_split(config).to_json(), "design_training_seed": 0,
                         "training": list(config.train_seeds)},
                  durations=log["durations"])
    return results


def _agreement(sel: list[dict[str, Any]]) -> float | None:
    n = sum(r["decisions"] for r in sel)
    return sum(r["agreements"] for r in sel) / n if n else None


def _reached(r: dict[str, Any], task: str) -> bool:
    seq = r.get("sequence", [])
    later = TASKS[TASKS.index(task) + 1 :]
    return any(s.endswith(tuple(later)) for s in seq)


def _fig20(rec: dict[str, Any], models: Path, cfg: Config, out_dir: Path) -> dict[str, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = _load_models(models, cfg, cfg.heads)
    lat = m["encoder"].encode_frames(rec["frames_head"], rec["frames_wrist"])
    enc: GearStateEncoder = m["encoder"]
    traces = {"head": m["gse_views"]["head"].score(lat[:, enc.head_slice()]),
              "wrist": m["gse_views"]["wrist"].score(lat[:, enc.wrist_slice()]),
              "both": m["gse"].score(lat)}
    fig, ax = plt.subplots(figsize=(7, 3))
    for k, v in traces.items():
        ax.plot(v, label=f"{k} camera" if k != "both" else "head + wrist (composer)")
    ax.set_xlabel("control step")
    ax.set_ylabel("goal score")
    import textwrap

    title = f"Fig 20: goal score along composed run (seed {rec['seed']}): {' → '.join(rec['sequence'])}"
    ax.set_title("\n".join(textwrap.wrap(title, 100)), fontsize=7)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / f"{NAME}_fig20.png", dpi=120)
    plt.close(fig)
    idx = np.linspace(0, len(rec["frames_head"]) - 1, 8).round().astype(int)
    strip = np.concatenate([np.concatenate([rec["frames_head"][i], rec["frames_wrist"][i]], 0) for i in idx], 1)
    from PIL import Image

    Image.fromarray(strip).resize((strip.shape[1] * 2, strip.shape[0] * 2), Image.NEAREST).save(
        out_dir / f"{NAME}_strip.png")
    return {"seed": rec["seed"], "sequence": rec["sequence"], **{k: v.tolist() for k, v in traces.items()}}


def write_run_video(rec: dict[str, Any], path: Path) -> str:
    """MP4 of a recorded composed run (head over wrist camera, 4× upscaled) with the running skill and the
    composer's value of it overlaid on every frame; a frame strip PNG beside it."""
    from skillweave.data.video import frame_strip, write_video

    frames = np.concatenate([rec["frames_head"], rec["frames_wrist"]], axis=1)
    captions: list[str | None] = [f"start: seed {rec['seed']}"]
    for d in rec["trace"]["decisions"]:
        if d.get("outcome") is None:
            continue
        score = d["scores"].get(d["chosen"])
        label = f"{d['chosen']}  value {score:.2f}" if score is not None else str(d["chosen"])
        captions += [f"{label}  ({d['outcome']['status']})"] * int(d["outcome"]["steps"])
    captions = (captions + [captions[-1]] * len(frames))[: len(frames)]
    write_video(frames, path, fps=20, captions=captions, scale=4)
    frame_strip(frames, path.with_suffix(".png"), n=8, captions=captions, scale=3)
    return path.name


def export_assets(models: Path, cfg: Config, dest: Path) -> Path:
    """Copy the models one composed run needs (VAEs, CNN heads, DMPs, retrieval activations, initiation
    sets, GSEs; not the demonstrations) from a run's ``models`` folder to ``dest``, under the same hashed
    names, so :func:`composed_demo` can load them — what ``skillweave demo`` ships (a few MB)."""
    import shutil

    P = model_paths(cfg, Path(models))
    keys = ["vae_head", "vae_wrist", "dynamics", "initiation", "gse_head", "gse_wrist",
            *(f"cnn_{t}_small" for t in TASKS), *(f"dmp_{t}" for t in TASKS)]
    dest.mkdir(parents=True, exist_ok=True)
    for k in keys:
        if not P[k].exists():
            raise InvalidInputError(f"{P[k]} is missing: train the models first (skillweave reproduce {NAME})")
        target = dest / P[k].name
        if target.exists():
            shutil.rmtree(target) if target.is_dir() else target.unlink()
        (shutil.copytree if P[k].is_dir() else shutil.copy2)(P[k], target)
    return dest


def composed_demo(models: Path, out_dir: Path, seed: int = 6000, cfg: Config | None = None) -> dict[str, Any]:
    """One composed gear-assembly run from saved models, written as MP4 + frame strip + trace JSON."""
    cfg = cfg or make_config(True, None)
    out_dir.mkdir(parents=True, exist_ok=True)
    rec = _trial_cell("composed", "composed", "full", seed, str(models), cfg, record=True, lookahead=cfg.lookahead)
    (out_dir / f"{NAME}-trace.json").write_text(json.dumps(rec["trace"], indent=1))
    return {"success": rec["success"], "sequence": rec["sequence"],
            "video": write_run_video(rec, out_dir / f"{NAME}_composed.mp4"), "wall_s": rec["wall_s"]}
