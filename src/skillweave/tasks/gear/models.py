"""The gear assembly's learned models: how each is trained from the demonstrations, how a set of them is
loaded for composition, and the shipped model set (``assets/gear-assembly``) with a manifest that pins every
file's sha256, so a missing or corrupt asset is refused by name instead of failing deep inside a load.

A model set is a mapping *role → path*; roles: ``vae_head``, ``vae_wrist``, ``cnn_<task>_small``,
``cnn_insert_<head>`` (Table 1's heads), ``dmp_<task>``, ``dynamics`` (a folder of recorded activations per
skill), ``initiation`` (decision points as safetensors), ``gse_head``, ``gse_wrist``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.episode import STATE, Episode
from skillweave.core.files import file_sha256
from skillweave.core.validation import InvalidInputError
from skillweave.tasks.gear.encoder import HEAD, WRIST, GearStateEncoder
from skillweave.tasks.gear.kinematics import SUBTASKS
from skillweave.tasks.gear.library import CART, DELTA, SKILL_NAMES, cartesian_labels, shared_kinematics

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "gear-assembly"
MANIFEST = "manifest.json"
# what one composed run needs (not the demonstrations): what ``skillweave demo`` ships
ASSET_ROLES = ("vae_head", "vae_wrist", "dynamics", "initiation", "gse_head", "gse_wrist",
               *(f"cnn_{t}_small" for t in SUBTASKS), *(f"dmp_{t}" for t in SUBTASKS))


@dataclass
class GearModels:
    """A loaded model set. ``gse``/``gse_views`` are ``None`` and ``dynamics`` is empty until trained."""

    cnn: dict[str, Any]
    cnn_heads: dict[str, Any]
    dmp: dict[str, Any]
    encoder: GearStateEncoder
    gse_views: dict[str, Any] | None = None
    gse: Any = None
    dynamics: dict[str, Any] = field(default_factory=dict)
    initiation: Any = None


_LOADED: dict[tuple, GearModels] = {}


def clear_loaded() -> None:
    """Forget the model sets this process has loaded."""
    _LOADED.clear()


def load_models(paths: Mapping[str, Path], horizon: int, heads: Sequence[str] = ("small",)) -> GearModels:
    """Load a model set (cached per process while the same files exist).

    Args:
        paths: role → path (see the module docstring); ``cnn_insert_<h>`` for every head in ``heads`` that
            exists is loaded into ``cnn_heads``; the GSEs, dynamics and initiation model when they exist.
        horizon: n of the composer: the retrieval models resample each recorded activation at n + 1 phases.
    """
    key = (tuple(sorted((k, str(v), Path(v).exists()) for k, v in paths.items())), horizon, tuple(heads))
    if key in _LOADED:
        return _LOADED[key]
    from safetensors.numpy import load_file

    from skillweave.dynamics.activations import load_activation_log
    from skillweave.dynamics.initiation import InitiationData, InitiationModel
    from skillweave.dynamics.retrieval import RetrievalModel
    from skillweave.networks.checkpoint import load_checkpoint
    from skillweave.representation.vae import VAE
    from skillweave.scoring.adapters import ViewEnsembleScorer
    from skillweave.scoring.gse import GoalScoreEstimator
    from skillweave.skills.dmp import DMPModel

    P = {k: Path(v) for k, v in paths.items()}
    cnn = {t: load_checkpoint(P[f"cnn_{t}_small"]) for t in SUBTASKS}  # a policy or an ensemble of them
    m = GearModels(
        cnn=cnn,
        cnn_heads={h: load_checkpoint(P[f"cnn_insert_{h}"]) for h in heads
                   if f"cnn_insert_{h}" in P and P[f"cnn_insert_{h}"].exists()},
        dmp={t: DMPModel.load(P[f"dmp_{t}"]) for t in SUBTASKS},
        encoder=GearStateEncoder(VAE.load(P["vae_head"]), VAE.load(P["vae_wrist"]), cnn["insert"]),
    )
    if P["gse_head"].exists() and P["gse_wrist"].exists():
        m.gse_views = {"head": GoalScoreEstimator.load(P["gse_head"]), "wrist": GoalScoreEstimator.load(P["gse_wrist"])}
        m.gse = ViewEnsembleScorer([(m.gse_views["head"], m.encoder.head_slice()),
                                    (m.gse_views["wrist"], m.encoder.wrist_slice())])
    if P["initiation"].exists():
        m.dynamics = {n: RetrievalModel(a, horizon) for n, a in load_activation_log(P["dynamics"]).items()}
        arr = load_file(str(P["initiation"]))
        m.initiation = InitiationModel(InitiationData(arr["states"], arr["applicable"].astype(bool), list(SKILL_NAMES)))
    _LOADED[key] = m
    return m


# -- training ---------------------------------------------------------------------------------------------
def fit_vae(images: np.ndarray, latent_dim: int, epochs: int, seed: int) -> Any:
    """A VAE (β = 0.5) on camera frames (N, H, W, 3)."""
    from skillweave.representation.vae import VAE, VAEConfig

    vae = VAE(VAEConfig(latent_dim=latent_dim, epochs=epochs, beta=0.5, seed=seed))
    vae.fit(images)
    return vae


def fit_policy(episodes: Sequence[Episode], task: str, head: str, epochs: int, vae_weight: float,
               min_log_scale: float, seed: int, cartesian: bool = False, width: int = 16) -> Any:
    """A behaviour-cloned CNN policy of one sub-task (BC NLL of an MDN over the next action + VAE loss).

    Pick and move read the head camera and predict Δ joint targets (``action.delta``); the insert reads the
    wrist camera, and with ``cartesian`` predicts the grip site's Δ (``action.cartesian``, recovered from the
    Δ joint labels by forward kinematics: the scripted insert's own action). Deep heads (``resnet18`` /
    ``resnet50``) are built ``width`` channels wide.
    """
    from skillweave.skills.neural import NeuralPolicy, NeuralPolicyConfig

    action_key = DELTA
    if cartesian:
        kin, _ = shared_kinematics()
        episodes = [Episode({**e.features, CART: cartesian_labels(kin, e[STATE], e[DELTA])}, e.metadata)
                    for e in episodes]
        action_key = CART
    extra = {"encoder_kwargs": {"width": width}} if head != "small" else {}
    pol = NeuralPolicy(NeuralPolicyConfig(image_key=WRIST if task == "insert" else HEAD, action_key=action_key,
                                          state_key=STATE, encoder=head, epochs=epochs, n_mixtures=5,
                                          latent_dim=16, vae_weight=vae_weight, min_log_scale=min_log_scale,
                                          seed=seed, **extra))
    pol.fit(episodes)
    return pol


def fit_goal_scorer(latents: Sequence[np.ndarray], epochs: int, input_noise: float, seed: int,
                    progress: bool = False) -> Any:
    """One view's Goal Score Estimator (MDN, 24 components) on the planning-state slices (T_i, d') of the
    GSE demonstrations, labelled t/(T−1)."""
    from skillweave.scoring.gse import GoalScoreEstimator, GSEConfig

    g = GoalScoreEstimator(GSEConfig(feature_keys=("latent",), epochs=epochs, n_mixtures=24, batch_size=120,
                                     input_noise=input_noise, seed=seed))
    g.fit([Episode({"latent": x}) for x in latents], progress=progress)
    return g


# -- the shipped model set --------------------------------------------------------------------------------
def _files(path: Path) -> list[Path]:
    return sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]


def export_assets(paths: Mapping[str, Path], dest: Path) -> Path:
    """Copy the models of :data:`ASSET_ROLES` to ``dest`` under their own names and write ``manifest.json``
    (role → name, file → sha256) — what ``skillweave demo`` ships (a few MB)."""
    dest.mkdir(parents=True, exist_ok=True)
    for k in ASSET_ROLES:
        src = Path(paths[k])
        if not src.exists():
            raise InvalidInputError(f"{src} is missing: train the models first (skillweave reproduce gear-assembly)")
        target = dest / src.name
        if target.exists():
            shutil.rmtree(target) if target.is_dir() else target.unlink()
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, target)
    write_manifest(dest, {k: Path(paths[k]).name for k in ASSET_ROLES})
    return dest


def write_manifest(folder: Path, roles: Mapping[str, str]) -> Path:
    """``folder/manifest.json``: each role's entry in ``folder`` and the sha256 of every file under it."""
    files = {str(p.relative_to(folder)): file_sha256(p) for r in roles.values() for p in _files(folder / r)}
    path = folder / MANIFEST
    path.write_text(json.dumps({"roles": dict(roles), "files": files}, indent=1, sort_keys=True) + "\n")
    return path


def asset_paths(folder: Path = ASSETS) -> dict[str, Path]:
    """role → path of a shipped model set, after checking every file against ``manifest.json``.

    Raises:
        InvalidInputError: naming the manifest when it is missing or malformed, or the file that is missing
            or whose content does not match its sha256.
    """
    folder = Path(folder)
    man = folder / MANIFEST
    try:
        doc = json.loads(man.read_text())
        roles, files = doc["roles"], doc["files"]
    except FileNotFoundError as e:
        raise InvalidInputError(f"{man} is missing: the gear model set has no manifest") from e
    except (ValueError, KeyError, TypeError) as e:
        raise InvalidInputError(f"{man} is not a gear model manifest (needs 'roles' and 'files'): {e}") from e
    missing = sorted(set(ASSET_ROLES) - set(roles))
    if missing:
        raise InvalidInputError(f"{man}: roles {missing} are missing")
    for rel, digest in files.items():
        p = folder / rel
        if not p.is_file():
            raise InvalidInputError(f"gear model file {p} is missing (listed in {man})")
        if file_sha256(p) != digest:
            raise InvalidInputError(f"gear model file {p} is corrupt: its sha256 does not match {man}")
    out = {k: folder / roles[k] for k in ASSET_ROLES}
    for k, p in out.items():
        if not p.exists():
            raise InvalidInputError(f"gear model {p} (role {k!r}) is missing")
    return out
