"""A generic behaviour-cloned image policy skill (thesis §3.4.2, Fig 14).

Network: encoder head (``networks.make_encoder``) → VAE latent z (μ, log σ²) → MLP → MDN over the next
action / joint targets; an auxiliary decoder reconstructs the image from z. Loss = BC NLL of the action
under the MDN + ``vae_weight`` · (Gaussian reconstruction NLL + β·KL). Adam (lr 1e-3, weight decay 1e-6).
Optionally a state vector (``state_key``) is concatenated to z.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from skillweave.core.episode import Episode, check_episodes
from skillweave.core.interfaces import Dynamics
from skillweave.core.skill import Skill, SkillStatus
from skillweave.core.validation import InvalidInputError
from skillweave.networks import (
    ConvDecoder,
    MDNHead,
    make_encoder,
    mdn_mean,
    mdn_mode_mean,
    mdn_nll,
    mdn_sample,
)
from skillweave.networks.checkpoint import (
    CONFIG_FILE,
    NORMALIZATION_FILE,
    Checkpoint,
    Checkpointable,
    CheckpointData,
    load_state_strict,
)
from skillweave.networks.normalization import FeatureNormalizer, images_to_unit
from skillweave.networks.training import TrainReport, train_with
from skillweave.representation.losses import gaussian_kl, reparameterize


@dataclass
class NeuralPolicyConfig:
    """Settings of the behaviour-cloned image policy.

    Args:
        image_key: image feature the policy reads, frames (H, W, C), H and W multiples of 8.
        action_key: feature holding the target action / joint targets, (A,).
        state_key: optional vector feature concatenated to the latent.
        encoder: ``"small"`` | ``"resnet18"`` | ``"resnet50"``.
        encoder_kwargs: passed to ``networks.make_encoder`` (e.g. ``{"width": 16}`` for a narrow ResNet).
        feature_dim / latent_dim / hidden: encoder output, VAE latent and policy MLP widths.
        n_mixtures: MDN components over the action.
        vae_weight / beta: weight of the VAE loss and of its KL term.
        recon_sigma: pixel σ of the Gaussian reconstruction likelihood.
        action_mode: ``"mode"`` (mean of the most likely component), ``"mean"`` or ``"sample"``.
        min_log_scale: lower clamp of the MDN's log σ (normalised action units); raising it keeps a
            near-discrete action dimension from dominating the NLL with ever narrower components.
    """

    image_key: str = "observation.images.head"
    action_key: str = "action"
    state_key: str | None = None
    encoder: str = "small"
    encoder_kwargs: dict[str, Any] = field(default_factory=dict)
    feature_dim: int = 64
    latent_dim: int = 16
    hidden: tuple[int, ...] = (128, 128)
    n_mixtures: int = 5
    vae_weight: float = 1.0
    beta: float = 0.1
    recon_sigma: float = 0.1
    action_mode: str = "mode"
    min_log_scale: float = -6.0
    epochs: int = 100
    batch_size: int = 120
    lr: float = 1e-3
    weight_decay: float = 1e-6
    val_fraction: float = 0.1
    patience: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        self.hidden = tuple(self.hidden)
        if not isinstance(self.encoder_kwargs, dict):
            raise InvalidInputError(f"encoder_kwargs must be a dict, got {type(self.encoder_kwargs).__name__}")
        self.encoder_kwargs = dict(self.encoder_kwargs)
        if self.action_mode not in ("mode", "mean", "sample"):
            raise InvalidInputError(f"action_mode must be 'mode', 'mean' or 'sample', got {self.action_mode!r}")


class _PolicyNet(nn.Module):
    def __init__(self, cfg: NeuralPolicyConfig, img: FeatureNormalizer, state_dim: int, action_dim: int) -> None:
        super().__init__()
        self.encoder = make_encoder(cfg.encoder, img.in_shape, cfg.feature_dim, **cfg.encoder_kwargs)
        self.mu = nn.Linear(cfg.feature_dim, cfg.latent_dim)
        self.logvar = nn.Linear(cfg.feature_dim, cfg.latent_dim)
        self.decoder = ConvDecoder(cfg.latent_dim, img.in_shape)
        layers: list[nn.Module] = []
        d = cfg.latent_dim + state_dim
        for h in cfg.hidden:
            layers += [nn.Linear(d, h), nn.LeakyReLU(0.2)]
            d = h
        self.trunk = nn.Sequential(*layers)
        self.mdn = MDNHead(d, action_dim, cfg.n_mixtures, min_log_scale=cfg.min_log_scale)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.nn.functional.leaky_relu(self.encoder(x), 0.2)
        return self.mu(h), self.logvar(h).clamp(-10, 5)

    def policy(self, z: torch.Tensor, state: torch.Tensor | None):
        return self.mdn(self.trunk(z if state is None else torch.cat([z, state], 1)))


class NeuralPolicy(Checkpointable, kind="NeuralPolicy"):
    """Behaviour-cloned image policy: :meth:`fit` on episodes, :meth:`act` on images, save/load.

    Args:
        config: see :class:`NeuralPolicyConfig`.
    """

    def __init__(self, config: NeuralPolicyConfig | None = None) -> None:
        self.config = config or NeuralPolicyConfig()
        self.norms: dict[str, FeatureNormalizer] = {}
        self.net: _PolicyNet | None = None
        self.report: TrainReport | None = None

    @property
    def action_dim(self) -> int:
        return self.norms["action"].frame_shape[0]

    def _build(self) -> _PolicyNet:
        sd = self.norms["state"].in_shape[0] if "state" in self.norms else 0
        return _PolicyNet(self.config, self.norms["image"], sd, self.action_dim)

    def fit(self, episodes: Sequence[Episode], progress: bool = False) -> TrainReport:
        """Behaviour cloning (+ VAE loss) on every frame of ``episodes``."""
        cfg = self.config
        keys = [cfg.image_key, cfg.action_key] + ([cfg.state_key] if cfg.state_key else [])
        check_episodes(episodes, keys)
        img = np.concatenate([ep[cfg.image_key] for ep in episodes])
        act = np.concatenate([ep[cfg.action_key] for ep in episodes]).astype(np.float32)
        if img.ndim != 4:
            raise InvalidInputError(f"{cfg.image_key!r} must hold images (T, H, W, C), got per-frame {img.shape[1:]}")
        if act.ndim != 2:
            raise InvalidInputError(f"{cfg.action_key!r} must hold vectors (T, A), got per-frame {act.shape[1:]}")
        if len(img) < 2:
            raise InvalidInputError("behaviour cloning needs at least 2 frames")
        torch.manual_seed(cfg.seed)
        self.norms = {
            "image": FeatureNormalizer.fit(img, cfg.image_key),
            "action": FeatureNormalizer.fit(act, cfg.action_key),
        }
        st = None
        if cfg.state_key:
            s = np.concatenate([ep[cfg.state_key] for ep in episodes]).astype(np.float32)
            self.norms["state"] = FeatureNormalizer.fit(s.reshape(len(s), -1), cfg.state_key)
            st = self.norms["state"].transform(s)
        self.net = net = self._build()
        x = self.norms["image"].transform(img)
        target_img = images_to_unit(img)
        a = self.norms["action"].transform(act)
        n = len(x)
        perm = torch.from_numpy(np.random.default_rng(cfg.seed).permutation(n))
        n_val = round(cfg.val_fraction * n) if cfg.patience is not None else 0
        val, train = perm[:n_val], perm[n_val:]

        def losses(rows: torch.Tensor, sample: bool) -> torch.Tensor:
            mu, logvar = net.encode(x[rows])
            z = reparameterize(mu, logvar) if sample else mu
            bc = mdn_nll(net.policy(z, None if st is None else st[rows]), a[rows])
            rec = ((net.decoder(z) - target_img[rows]) ** 2).flatten(1).mean(1) * (0.5 / cfg.recon_sigma**2)
            kl = gaussian_kl(mu, logvar).mean(1)
            return (bc + cfg.vae_weight * (rec + cfg.beta * kl)).mean()

        val_fn = (lambda: float(losses(val, False))) if n_val else None
        self.report = train_with(cfg, [net], lambda idx: losses(train[idx], True), len(train), val_fn, "BC policy",
                                 progress)
        return self.report

    @torch.no_grad()
    def act(
        self, image: np.ndarray, state: np.ndarray | None = None, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """Action for one image (H, W, C) → (A,), or a batch (N, H, W, C) → (N, A)."""
        if self.net is None:
            raise RuntimeError("the policy is not trained; call fit() or load()")
        image = np.asarray(image)
        single = image.ndim == 3
        imgs = self.norms["image"].check(image[None] if single else image, self.config.image_key)
        st = None
        if "state" in self.norms:
            if state is None:
                raise InvalidInputError(f"this policy also reads {self.config.state_key!r}; pass state")
            s = np.asarray(state, np.float32).reshape(len(imgs), -1)
            st = self.norms["state"].transform(self.norms["state"].check(s, self.config.state_key))
        self.net.eval()
        mu, _ = self.net.encode(self.norms["image"].transform(imgs))
        p = self.net.policy(mu, st)
        mode = self.config.action_mode
        if mode == "sample":
            g = torch.Generator().manual_seed(int((rng or np.random.default_rng()).integers(2**31)))
            out = mdn_sample(p, 1, g)[:, 0]
        else:
            out = mdn_mode_mean(p) if mode == "mode" else mdn_mean(p)
        n = self.norms["action"]
        a = out.numpy() * n.std + n.mean
        return a[0] if single else a

    @torch.no_grad()
    def encode(self, images: np.ndarray) -> np.ndarray:
        """Latent means, (N, H, W, C) → (N, latent_dim)."""
        if self.net is None:
            raise RuntimeError("the policy is not trained; call fit() or load()")
        imgs = self.norms["image"].check(np.asarray(images), self.config.image_key)
        return self.net.encode(self.norms["image"].transform(imgs))[0].numpy()

    # -- persistence: Checkpointable ------------------------------------------------------------------
    checkpoint_normalization = True

    def checkpoint_data(self) -> CheckpointData:
        """Settings, the network's weights and the image / action (/ state) normalisation stats."""
        if self.net is None:
            raise RuntimeError("nothing to save: the policy is not trained")
        return CheckpointData({"config": dataclasses.asdict(self.config)}, self.net.state_dict(),
                              {k: v.to_dict() for k, v in self.norms.items()})

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> NeuralPolicy:
        """Stats for exactly the features the config reads; mismatched config and weights raise."""
        return cls._from_parts(checkpoint.settings(NeuralPolicyConfig), checkpoint.normalization,
                               checkpoint.tensors, checkpoint.directory)

    @classmethod
    def _from_parts(cls, cfg: NeuralPolicyConfig, stats: Any, tensors: dict[str, torch.Tensor],
                    d: Path, prefix: str = "") -> NeuralPolicy:
        pol = NeuralPolicy(cfg)
        want = {"image", "action"} | ({"state"} if cfg.state_key else set())
        if not isinstance(stats, dict) or set(stats) != want:
            got = sorted(stats) if isinstance(stats, dict) else type(stats).__name__
            raise InvalidInputError(f"{d / NORMALIZATION_FILE} must map {sorted(want)} to stats, got {got}")
        pol.norms = {k: FeatureNormalizer.from_dict(v, f"{d / NORMALIZATION_FILE} [{k!r}]") for k, v in stats.items()}
        pol.net = pol._build()
        load_state_strict(pol.net, tensors, f"NeuralPolicy checkpoint {d}", prefix)
        pol.net.eval()
        return pol


class NeuralPolicyEnsemble(NeuralPolicy, kind="NeuralPolicyEnsemble"):
    """K behaviour-cloned policies trained alike but from different seeds; acts on their mean action.

    BC policies trained alike from different seeds can differ much in closed loop (the gear insert with
    Δ joint actions: 26, 21, 27 of 30 start states seated for seeds 0-2, their 3-member ensemble 28);
    averaging the members' actions (a deep ensemble, Lakshminarayanan et al. 2017) cancels part of that
    variance. :meth:`encode` is the first member's.

    Args:
        members: policies reading the same image / state / action keys (all trained, or all to be fitted
            by :meth:`fit`).
    """

    def __init__(self, members: Sequence[NeuralPolicy]) -> None:
        members = list(members)
        if not members:
            raise InvalidInputError("an ensemble needs at least one member")
        keys = {(m.config.image_key, m.config.state_key, m.config.action_key,
                 None if m.net is None else m.action_dim) for m in members}
        if len(keys) > 1:
            raise InvalidInputError(f"ensemble members read or act differently: {sorted(keys, key=str)}")
        super().__init__(members[0].config)
        self.members = members
        self.norms, self.net = members[0].norms, members[0].net

    def fit(self, episodes: Sequence[Episode], progress: bool = False) -> TrainReport:
        """Fit every member (each with its own config and seed); the first member's report."""
        reports = [m.fit(episodes, progress) for m in self.members]
        self.norms, self.net = self.members[0].norms, self.members[0].net
        return reports[0]

    def act(
        self, image: np.ndarray, state: np.ndarray | None = None, rng: np.random.Generator | None = None
    ) -> np.ndarray:
        """Mean of the members' actions; shapes as :meth:`NeuralPolicy.act`."""
        return np.mean([m.act(image, state, rng) for m in self.members], 0)

    def encode(self, images: np.ndarray) -> np.ndarray:
        return self.members[0].encode(images)

    def checkpoint_data(self) -> CheckpointData:
        """Every member's settings, weights (prefixed ``member<i>.``) and stats, in one checkpoint."""
        parts = [m.checkpoint_data() for m in self.members]
        tensors = {f"member{i}.{k}": v for i, p in enumerate(parts) for k, v in p.tensors.items()}
        return CheckpointData({"members": [p.config["config"] for p in parts]}, tensors,
                              [p.normalization for p in parts])

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> NeuralPolicyEnsemble:
        d, members, stats = checkpoint.directory, checkpoint.config.get("members"), checkpoint.normalization
        if not isinstance(members, list) or not members or not isinstance(stats, list) or len(stats) != len(members):
            raise InvalidInputError(f"{d}: config.json must list the members' settings and {NORMALIZATION_FILE} "
                                    "one stats entry per member")
        policies = []
        for i, raw in enumerate(members):
            cfg = Checkpoint(d, checkpoint.kind, {"config": raw}, {}).settings(NeuralPolicyConfig)
            policies.append(NeuralPolicy._from_parts(cfg, stats[i], checkpoint.tensors, d, f"member{i}."))
        return cls(policies)

    @classmethod
    def load(cls, directory: str | Path) -> NeuralPolicyEnsemble:
        """Load an ensemble; the older layout (one checkpoint per member in ``member<i>/``) still loads."""
        d = Path(directory)
        if (d / CONFIG_FILE).is_file():
            return super().load(d)
        paths = sorted(d.glob("member*"), key=lambda p: int(p.name[len("member"):]))
        if not paths:
            raise InvalidInputError(f"{d} holds no ensemble checkpoint ({CONFIG_FILE}) and no members (member0, ...)")
        return cls([NeuralPolicy.load(p) for p in paths])


class NeuralSkill(Skill):
    """Skill wrapping a :class:`NeuralPolicy`.

    S_ω is the image ``shared_state[image_key]`` (plus ``state_key`` as a dict when the policy reads
    one); A_ω is the policy's action (A,), clipped to ``action_low``/``action_high``.

    Args:
        name: skill name.
        policy: a trained policy.
        action_low / action_high: bounds of A_ω (scalars or (A,) arrays).
        to_env: maps (action, shared state) → environment action; default identity.
        can_start: I_ω predicate on the shared state; default always.
        termination: β_ω on the shared state; default 0 (the step cap below or the composer ends it).
        max_steps: the activation ends after this many steps with ``TIMEOUT`` unless β_ω says the goal was
            reached (``None``: no own cap).
        dynamics: D_ω over the composer's planning state.
    """

    def __init__(
        self,
        name: str,
        policy: NeuralPolicy,
        action_low: float | np.ndarray = -np.inf,
        action_high: float | np.ndarray = np.inf,
        to_env: Callable[[np.ndarray, Any], Any] | None = None,
        can_start: Callable[[Any], bool] | None = None,
        termination: Callable[[Any], float] | None = None,
        max_steps: int | None = None,
        dynamics: Dynamics | None = None,
    ) -> None:
        if policy.net is None:
            raise InvalidInputError(f"NeuralSkill {name!r} needs a trained policy")
        cfg = policy.config
        h, w, c = policy.norms["image"].frame_shape
        img_space = gym.spaces.Box(0, 255, (h, w, c), np.uint8)
        if cfg.state_key:
            sd = policy.norms["state"].frame_shape
            obs_space: gym.Space = gym.spaces.Dict(
                {cfg.image_key: img_space, cfg.state_key: gym.spaces.Box(-np.inf, np.inf, sd, np.float64)}
            )
        else:
            obs_space = img_space
        a = policy.action_dim
        self.low = np.broadcast_to(np.asarray(action_low, np.float64), (a,)).copy()
        self.high = np.broadcast_to(np.asarray(action_high, np.float64), (a,)).copy()
        super().__init__(name, obs_space, gym.spaces.Box(self.low, self.high, (a,), np.float64), dynamics)
        self.policy = policy
        self._to_env, self._can_start, self._termination = to_env, can_start, termination
        self.max_steps = max_steps

    def observe(self, shared_state: Any) -> Any:
        cfg = self.policy.config
        if cfg.state_key:
            return {
                cfg.image_key: shared_state[cfg.image_key],
                cfg.state_key: np.asarray(shared_state[cfg.state_key], np.float64),
            }
        return shared_state[cfg.image_key]

    def act(self, observation: Any) -> np.ndarray:
        cfg = self.policy.config
        if cfg.state_key:
            a = self.policy.act(observation[cfg.image_key], observation[cfg.state_key][None], rng=self.rng)
        else:
            a = self.policy.act(observation, rng=self.rng)
        return np.clip(np.asarray(a, np.float64), self.low, self.high)

    def to_env_action(self, action: np.ndarray, shared_state: Any = None) -> Any:
        return self._to_env(action, shared_state) if self._to_env is not None else action

    def can_start(self, shared_state: Any) -> bool:
        return True if self._can_start is None else bool(self._can_start(shared_state))

    def termination(self, shared_state: Any) -> float:
        p = 0.0 if self._termination is None else float(self._termination(shared_state))
        if p < 1.0 and self.max_steps is not None and self._steps >= self.max_steps:
            # its own cap is a timeout, not a success: outcome models learn from how activations end
            self.finish(SkillStatus.TIMEOUT, f"own step cap {self.max_steps} reached")
            return 1.0
        return p
