"""Training the gear assembly's models from scratch, cached by content: scripted demonstrations (recorded
with the crash-safe episode recorder), VAEs and CNN policies, DMPs from MP trajectories, rollout collection
(every pick × move × insert sequence with random applicable skills mixed in) → per-skill retrieval models and
an initiation model, and the per-camera GSEs.

Each artifact lives under ``root/<name>-<hash>`` (:func:`model_paths`), where the hash covers the settings
that shape it and its inputs' hashes, so a changed setting retrains only what depends on it. The steps run
as seeded cells (``sweep.run_cells``); a training seed changes every random choice of training.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # rendering is headless; must precede any mujoco import

from skillweave.core.files import write_atomic
from skillweave.core.validation import InvalidInputError
from skillweave.sweep import SweepBackend, run_cells
from skillweave.tasks.gear.kinematics import SUBTASKS as TASKS

INSERT_ACTIONS = ("joint", "cartesian")


@dataclass
class TrainingConfig:
    """How the gear models are trained (the values the reproduction uses; docs/gear-assembly.md says why).

    Args:
        train_seed: the training seed of these models (every stream below is offset by it: :meth:`seed`).
        composer: ``ComposerConfig`` (``None``: ``tasks.gear.library.composer_config()``); its horizon sets the
            retrieval models' phases, its activation budget the exploration episodes'.
        explore_epsilon / explore_repeats: rollout collection's chance of a random applicable skill per
            decision, and episodes per pick × move × insert sequence.
        n_demos / n_gse_demos / n_dmp_refs: CNN demonstrations, GSE demonstrations, MP trajectories per DMP.
        heads: CNN insert encoder heads (Table 1; the first is the one composed).
        cnn_min_log_scale: lower clamp of each CNN's MDN log σ. The insert's Cartesian descent step is
            near-discrete (0 or 4 mm); at the library's −6 the NLL rewards ever narrower components on it
            over the visual alignment (30 post-move start states: 14/30 seated at −6, 30/30 at −2).
        cnn_members: members of each sub-task's small CNN (> 1: a ``NeuralPolicyEnsemble`` acting on their
            mean action, member j trained with seed ``train_seed + 1000 j``). One insert CNN
            trained from a training seed's demonstrations can stall in closed loop where another seed's does
            not (design start states 0-19, training seed 1: members 5, 13, 18 of 20 seated, their ensemble
            18; training seed 0: 20 and 20, ensemble 20).
        insert_action: the CNN insert's output: ``"joint"`` (Δ joint targets, like pick and move) or
            ``"cartesian"`` (Δ grip site, joints by IK: 30, 30, 29/30 seated vs Δ joints 26, 21, 27/30 over
            training seeds 0-2).
        demo_insert_noise / demo_hold_steps: the demonstrator's insert perturbation (m) and seated hold.
    """

    train_seed: int = 0
    composer: Any = None
    explore_epsilon: float = 0.15
    explore_repeats: int = 1
    n_demos: int = 50
    n_gse_demos: int = 5
    n_dmp_refs: int = 5
    heads: tuple[str, ...] = ("small", "resnet18", "resnet50")
    image_size: int = 64
    cnn_epochs: dict[str, int] = field(default_factory=lambda: {"pick": 8, "move": 10, "insert": 60})
    cnn_vae_weight: dict[str, float] = field(default_factory=lambda: {"pick": 0.5, "move": 0.5, "insert": 0.1})
    cnn_min_log_scale: dict[str, float] = field(default_factory=lambda: {"pick": -6.0, "move": -6.0, "insert": -2.0})
    cnn_frame_stride: dict[str, int] = field(default_factory=lambda: {"pick": 2, "move": 1, "insert": 1})
    cnn_members: dict[str, int] = field(default_factory=lambda: {"pick": 1, "move": 1, "insert": 3})
    head_epochs: dict[str, int] = field(default_factory=lambda: {"resnet18": 10, "resnet50": 6})
    resnet_width: int = 16
    vae_epochs: int = 8
    vae_frame_stride: int = 8
    gse_epochs: int = 150
    gse_input_noise: float = 0.3
    latent_dim: int = 8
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

    def __post_init__(self) -> None:
        if self.insert_action not in INSERT_ACTIONS:
            raise InvalidInputError(f"insert_action must be one of {INSERT_ACTIONS}, got {self.insert_action!r}")
        if self.composer is None:
            from skillweave.tasks.gear.library import composer_config

            self.composer = composer_config()


def _h(*parts: Any) -> str:
    return hashlib.sha1(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:10]


def model_paths(cfg: TrainingConfig, root: Path) -> dict[str, Path]:
    """Where each artifact is cached: ``root/<name>-<hash of its own settings and of its inputs' hashes>``
    (changing the CNN epochs retrains the CNNs and what was learned from their rollouts, not the VAEs).
    Settings join a hash only where they differ from their first value, so older caches stay valid."""
    ts = [cfg.train_seed] if cfg.train_seed else []
    demo = _h("demos-v4", cfg.image_size, cfg.n_demos, cfg.n_gse_demos, cfg.demo_seed0, cfg.gse_seed0,
              cfg.demo_insert_noise, cfg.demo_hold_steps, *ts)
    vae = _h(demo, cfg.latent_dim, cfg.vae_epochs, cfg.vae_frame_stride)
    cnn = {(t, hd): _h(demo, t, hd, cfg.cnn_epochs[t] if hd == "small" else cfg.head_epochs.get(hd),
                       cfg.cnn_frame_stride.get(t, 1), cfg.cnn_vae_weight[t], cfg.resnet_width,
                       *([cfg.insert_action] if t == "insert" and cfg.insert_action != "joint" else []),
                       *([cfg.cnn_min_log_scale[t]] if cfg.cnn_min_log_scale[t] != -6.0 else []),
                       *([f"members{cfg.cnn_members.get(t, 1)}"] if hd == "small" and cfg.cnn_members.get(t, 1) != 1
                         else []))
           for t in TASKS for hd in (("small", *cfg.heads) if t == "insert" else ("small",))}
    dmp = _h("dmp-v1", cfg.n_dmp_refs, cfg.dmp_seed0, *ts)
    dyn = _h("explore-v3", vae, sorted(v for (t, hd), v in cnn.items() if hd == "small"), dmp,
             cfg.explore_epsilon, cfg.explore_repeats, cfg.dyn_seed0)
    gse = _h("planning-v3", vae, cnn[("insert", "small")], demo, cfg.gse_epochs, cfg.gse_input_noise)
    p = {"demos": root / f"demos-{demo}"}
    p.update({f"vae_{c}": root / f"vae_{c}-{vae}" for c in ("head", "wrist")})
    p.update({f"cnn_{t}_{hd}": root / f"cnn_{t}_{hd}-{v}" for (t, hd), v in cnn.items()})
    p.update({f"dmp_{t}": root / f"dmp_{t}-{dmp}" for t in TASKS})
    p["dynamics"] = root / f"activations-{dyn}"
    p["initiation"] = root / f"initiation-{dyn}.safetensors"
    p.update({n: root / f"{n}-{gse}" for n in ("gse_head", "gse_wrist")})
    return p


# -- cells (each sets its own threads and builds what it needs from the cached models) ----------------------
def world(cfg: TrainingConfig, render: bool = True) -> tuple[Any, Any, Any]:
    """(env, kinematics, skill geometry) of this process, with its threads fixed."""
    from skillweave.tasks.gear import library

    library.set_threads(cfg.torch_threads)
    return library.shared_env(cfg.image_size, render), *library.shared_kinematics()


def loaded_models(models: str, cfg: TrainingConfig) -> Any:
    """The model set of ``cfg`` under the folder ``models`` (cached per process)."""
    from skillweave.tasks.gear.models import load_models

    return load_models(model_paths(cfg, Path(models)), cfg.composer.horizon, cfg.heads)


def _demo_cell(seed: int, cfg: TrainingConfig) -> Any:
    from skillweave.tasks.gear.demonstrator import demonstrate

    env, kin, scfg = world(cfg)
    return demonstrate(env, kin, scfg, seed, insert_noise=cfg.demo_insert_noise, hold_steps=cfg.demo_hold_steps)


def _mp_reference_cell(seed: int, cfg: TrainingConfig) -> dict[str, np.ndarray]:
    from skillweave.tasks.gear.demonstrator import mp_references

    return mp_references(*world(cfg), seed)


def member_path(path: Path, j: int) -> Path:
    """Where member ``j`` of an ensemble CNN saved at ``path`` is kept until the ensemble is assembled."""
    return path.with_name(f"{path.name}-member{j}")


def _fit_cell(kind: str, out: str, cfg: TrainingConfig, models: str, task: str = "", head: str = "small",
              member: int | None = None) -> str:
    """Train one artifact (a VAE, a CNN policy or member ``member`` of an ensemble CNN) from the recorded
    demonstrations and save it to ``P[out]`` (a member: :func:`member_path`)."""
    from skillweave.data import load_episodes
    from skillweave.tasks.gear import demonstrator as demo
    from skillweave.tasks.gear.models import fit_policy, fit_vae

    world(cfg)
    P = model_paths(cfg, Path(models))
    demos = load_episodes(P["demos"], strict=True)
    if kind == "vae":
        key = demo.HEAD if out == "vae_head" else demo.WRIST
        imgs = np.concatenate([d[key] for d in demos])[:: cfg.vae_frame_stride]
        fit_vae(imgs, cfg.latent_dim, cfg.vae_epochs, cfg.train_seed).save(P[out])
        return out
    eps = demo.phase_episodes(demos[: cfg.n_demos], task, cfg.cnn_frame_stride.get(task, 1))
    epochs = cfg.cnn_epochs[task] if head == "small" else cfg.head_epochs.get(head, cfg.cnn_epochs[task])
    seed = cfg.train_seed + 1000 * (member or 0)
    pol = fit_policy(eps, task, head, epochs, cfg.cnn_vae_weight[task], cfg.cnn_min_log_scale[task], seed,
                     cartesian=task == "insert" and cfg.insert_action == "cartesian", width=cfg.resnet_width)
    pol.save(P[out] if member is None else member_path(P[out], member))
    return out


def _explore_cell(seq: tuple[str, ...], seed: int, models: str, cfg: TrainingConfig) -> tuple[dict[str, Any], Any]:
    """One rollout-collection episode following ``seq`` with random applicable skills mixed in."""
    from skillweave.dynamics.collect import ExplorationSchedule, collect_activations
    from skillweave.tasks.gear.library import SKILL_NAMES, make_library

    env, _, _ = world(cfg)
    m = loaded_models(models, cfg)
    lib = make_library(m, env, with_dynamics=False)
    sched = ExplorationSchedule(epsilon=cfg.explore_epsilon, max_activations=cfg.composer.max_activations // 2,
                                sequences=(tuple(seq),))
    return collect_activations(env, [lib[n] for n in SKILL_NAMES], m.encoder, [seed], sched,
                               max_steps_per_activation=200)


# -- training -------------------------------------------------------------------------------------------------
def clock() -> tuple[float, float]:
    """(wall, CPU of this process and its finished children) in seconds."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.perf_counter(), own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def stage(log: dict[str, Any], name: str, since: tuple[float, float]) -> tuple[float, float]:
    now = clock()
    log["durations"][f"{name}_s"] = now[0] - since[0]
    log.setdefault("cpu", {})[f"{name}_s"] = now[1] - since[1]
    return now


def train_models(cfg: TrainingConfig, models: Path, backend: SweepBackend, log: dict[str, Any],
                 deep_heads: bool = True) -> None:
    """Train (or reuse from ``models``) every model of ``cfg``; per-stage wall and CPU seconds go to
    ``log["durations"]`` / ``log["cpu"]``. ``deep_heads``: also Table 1's deeper insert heads."""
    from safetensors.numpy import save_file

    from skillweave.data import EpisodeRecorder, load_episodes
    from skillweave.dynamics.activations import Activations, load_activation_log, save_activation_log
    from skillweave.networks.checkpoint import is_saved
    from skillweave.skills.neural import NeuralPolicy, NeuralPolicyEnsemble
    from skillweave.tasks.gear import demonstrator as demo
    from skillweave.tasks.gear.library import METHODS, clear_shared, fit_dmps, set_threads
    from skillweave.tasks.gear.models import fit_goal_scorer, load_models

    set_threads(cfg.torch_threads)
    P = model_paths(cfg, models)
    t = clock()
    seeds = [cfg.seed(cfg.demo_seed0, i) for i in range(cfg.n_demos)]
    seeds += [cfg.seed(cfg.gse_seed0, i) for i in range(cfg.n_gse_demos)]
    have = {e.metadata["seed"]: e for e in (load_episodes(P["demos"]) if P["demos"].is_dir() else [])}
    todo = [s for s in seeds if s not in have]  # a recording cut off by a crash resumes with the missing seeds
    if todo:
        rec = EpisodeRecorder(P["demos"])
        for e in run_cells(_demo_cell, [{"seed": s, "cfg": cfg} for s in todo], backend, desc="demonstrations"):
            rec.write(e)
            have[e.metadata["seed"]] = e
    demos = [have[s] for s in seeds]
    bc, gse_demos = demos[: cfg.n_demos], demos[cfg.n_demos :]
    log["demos"] = {"n": len(bc), "success": float(np.mean([d.metadata["success"] for d in bc])),
                    "gse_success": float(np.mean([d.metadata["success"] for d in gse_demos])),
                    "frames": int(sum(len(d) for d in bc))}
    t = stage(log, "demonstrations", t)

    # The VAEs and CNNs need only the demonstrations: one batch of parallel cells, the insert CNN (~4x the
    # gradient steps of any other) first so the pool does not start it last.
    jobs: list[dict[str, Any]] = []
    for t_ in ("insert", "move", "pick"):
        k = cfg.cnn_members.get(t_, 1)
        jobs += [{"kind": "cnn", "task": t_, "out": f"cnn_{t_}_small", **({"member": j} if k > 1 else {})}
                 for j in range(k)]
    jobs += [{"kind": "vae", "out": f"vae_{cam}"} for cam in ("head", "wrist")]
    if deep_heads:
        jobs += [{"kind": "cnn", "task": "insert", "head": h, "out": f"cnn_insert_{h}"} for h in cfg.heads[1:]]
    todo = [{**j, "cfg": cfg, "models": str(models)} for j in jobs if not is_saved(P[j["out"]])
            and not ("member" in j and is_saved(member_path(P[j["out"]], j["member"])))]
    run_cells(_fit_cell, todo, backend, desc="training VAEs and CNN policies")
    for t_ in TASKS:  # assemble the ensembles from their members (kept, so a cut-off run resumes per member)
        k, path = cfg.cnn_members.get(t_, 1), P[f"cnn_{t_}_small"]
        if k > 1 and not is_saved(path):
            NeuralPolicyEnsemble([NeuralPolicy.load(member_path(path, j)) for j in range(k)]).save(path)
    t = stage(log, "cnn", t)

    if not all(is_saved(P[f"dmp_{t_}"]) for t_ in TASKS):
        refs = run_cells(_mp_reference_cell, [{"seed": cfg.seed(cfg.dmp_seed0, i), "cfg": cfg}
                                              for i in range(cfg.n_dmp_refs)], backend, desc="MP references for DMPs")
        for t_, dmp in fit_dmps(refs).items():
            dmp.save(P[f"dmp_{t_}"])
    t = stage(log, "dmp", t)

    if not P["initiation"].exists():
        seqs = [(f"{a}_pick", f"{b}_move", f"{c}_insert") for a in METHODS for b in METHODS for c in METHODS]
        cells = [{"seq": q, "seed": cfg.seed(cfg.dyn_seed0, r * len(seqs) + i), "models": str(models), "cfg": cfg}
                 for r in range(cfg.explore_repeats) for i, q in enumerate(seqs)]
        parts = run_cells(_explore_cell, cells, backend, desc="rollout collection")
        names = sorted({n for acts, _ in parts for n in acts})
        save_activation_log({n: Activations.concat([a[n] for a, _ in parts if n in a]) for n in names}, P["dynamics"])
        flags = np.concatenate([d.applicable for _, d in parts]).astype(np.uint8)
        init = {"states": np.concatenate([d.states for _, d in parts]), "applicable": flags}
        write_atomic(P["initiation"], lambda tmp: save_file(init, str(tmp)))  # marks the stage done: whole or absent
        clear_shared()
    log["dynamics_rollouts"] = {n: {"activations": len(a), "failure": a.failure_rate()}
                                for n, a in load_activation_log(P["dynamics"]).items()}
    t = stage(log, "dynamics", t)

    enc = load_models(P, cfg.composer.horizon, cfg.heads).encoder
    lat = [enc.encode_frames(d[demo.HEAD], d[demo.WRIST]) for d in gse_demos]
    for name, sl in (("gse_head", enc.head_slice()), ("gse_wrist", enc.wrist_slice())):
        if not is_saved(P[name]):
            fit_goal_scorer([x[:, sl] for x in lat], cfg.gse_epochs, cfg.gse_input_noise, cfg.train_seed,
                            progress=backend.progress).save(P[name])
    clear_shared()
    stage(log, "gse", t)


# -- the experiment ---------------------------------------------------------------------------------------
