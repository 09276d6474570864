"""Small VAE over image observations (encoder heads from ``networks``, latent 8 by default): the latent
state s_t of thesis Fig 14, with a decoder shared by the reconstruction and by the per-skill dynamics
predictions (so predicted futures can be rendered)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from skillweave.core.validation import InvalidInputError
from skillweave.networks import make_decoder, make_encoder
from skillweave.networks.checkpoint import (
    NORMALIZATION_FILE,
    Checkpoint,
    Checkpointable,
    CheckpointData,
    load_state_strict,
)
from skillweave.networks.normalization import FeatureNormalizer, images_to_unit, unit_to_images
from skillweave.networks.training import TrainReport, train_minibatch
from skillweave.representation.losses import gaussian_kl, reparameterize


@dataclass
class VAEConfig:
    """VAE settings.

    Args:
        latent_dim: d of the planning state s_t.
        encoder: image head kind (``"small"`` | ``"resnet18"`` | ``"resnet50"``).
        feature_dim: encoder output size.
        decoder: ``"broadcast"`` (spatial broadcast, default: learns object positions in few steps) or
            ``"conv"`` (transposed convolutions).
        beta: weight of the KL term.
        recon_sigma: pixel σ of the Gaussian reconstruction likelihood.
        foreground_weight: pixels are weighted 1 + w·|x − median frame|, so small objects on a static
            background are not drowned by it (0: plain likelihood).
    """

    latent_dim: int = 8
    encoder: str = "small"
    feature_dim: int = 128
    decoder: str = "broadcast"
    beta: float = 1.0
    recon_sigma: float = 0.1
    foreground_weight: float = 0.0
    epochs: int = 60
    batch_size: int = 120
    lr: float = 1e-3
    weight_decay: float = 1e-6
    seed: int = 0


class _VAENet(nn.Module):
    def __init__(self, cfg: VAEConfig, in_shape: tuple[int, ...]) -> None:
        super().__init__()
        self.encoder = make_encoder(cfg.encoder, in_shape, cfg.feature_dim)
        self.mu = nn.Linear(cfg.feature_dim, cfg.latent_dim)
        self.logvar = nn.Linear(cfg.feature_dim, cfg.latent_dim)
        self.decoder = make_decoder(cfg.decoder, cfg.latent_dim, in_shape)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.nn.functional.leaky_relu(self.encoder(x), 0.2)
        return self.mu(h), self.logvar(h).clamp(-10, 5)


class VAE(Checkpointable, kind="VAE"):
    """Image VAE: :meth:`fit` on frames, :meth:`encode` to latents, :meth:`decode` back to images."""

    def __init__(self, config: VAEConfig | None = None) -> None:
        self.config = config or VAEConfig()
        self.norm: FeatureNormalizer | None = None
        self.net: _VAENet | None = None
        self.report: TrainReport | None = None

    @property
    def latent_dim(self) -> int:
        return self.config.latent_dim

    @property
    def decoder(self) -> nn.Module:
        """The shared decoder module, latents (B, d) → images (B, C, H, W) in [0, 1]."""
        self._need()
        assert self.net is not None
        return self.net.decoder

    def _need(self) -> None:
        if self.net is None or self.norm is None:
            raise RuntimeError("the VAE is not trained; call fit() or load()")

    def fit(self, images: np.ndarray, progress: bool = False) -> TrainReport:
        """Train on frames, shape (N, H, W, C) uint8 (H, W multiples of 8)."""
        images = np.asarray(images)
        if images.ndim != 4 or images.shape[-1] not in (1, 3):
            raise InvalidInputError(f"VAE.fit needs images (N, H, W, C) with C in (1, 3), got {images.shape}")
        if len(images) < 2:
            raise InvalidInputError("VAE.fit needs at least 2 frames")
        cfg = self.config
        torch.manual_seed(cfg.seed)
        self.norm = FeatureNormalizer.fit(images, "VAE images")
        self.norm.check(images, "VAE images")
        self.net = net = _VAENet(cfg, self.norm.in_shape)
        x, target = self.norm.transform(images), images_to_unit(images)
        background = target.median(dim=0).values
        weight = 1.0 + cfg.foreground_weight * (target - background).abs().amax(1, keepdim=True)

        def loss(idx: torch.Tensor) -> torch.Tensor:
            mu, logvar = net.encode(x[idx])
            z = reparameterize(mu, logvar)
            err = weight[idx] * (net.decoder(z) - target[idx]) ** 2
            rec = err.flatten(1).sum(1) * (0.5 / cfg.recon_sigma**2)
            kl = gaussian_kl(mu, logvar).sum(1)
            return (rec + cfg.beta * kl).mean() / target[0].numel()

        self.report = train_minibatch(
            [net],
            loss,
            len(x),
            epochs=cfg.epochs,
            batch_size=cfg.batch_size,
            lr=cfg.lr,
            weight_decay=cfg.weight_decay,
            seed=cfg.seed,
            desc="VAE",
            progress=progress,
        )
        return self.report

    def image_tensor(self, images: np.ndarray) -> torch.Tensor:
        """Normalised network input for frames (N, H, W, C) → (N, C, H, W), checked against training shape."""
        self._need()
        assert self.norm is not None
        return self.norm.transform(self.norm.check(np.asarray(images), "VAE images"))

    @torch.no_grad()
    def encode(self, images: np.ndarray, batch_size: int = 512) -> np.ndarray:
        """Latent means, (N, H, W, C) → (N, d) float64."""
        x = self.image_tensor(images)
        assert self.net is not None
        self.net.eval()
        out = [self.net.encode(x[i : i + batch_size])[0] for i in range(0, len(x), batch_size)]
        return torch.cat(out).double().numpy() if out else np.zeros((0, self.latent_dim))

    @torch.no_grad()
    def decode(self, latents: np.ndarray, batch_size: int = 512) -> np.ndarray:
        """Images, (N, d) → (N, H, W, C) uint8."""
        self._need()
        assert self.net is not None
        z = np.asarray(latents, dtype=np.float32)
        if z.ndim != 2 or z.shape[1] != self.latent_dim:
            raise InvalidInputError(f"VAE.decode needs latents (N, {self.latent_dim}), got {z.shape}")
        self.net.eval()
        t = torch.from_numpy(z)
        out = [self.net.decoder(t[i : i + batch_size]) for i in range(0, len(t), batch_size)]
        return unit_to_images(torch.cat(out)) if out else np.zeros((0, *self.norm.frame_shape), np.uint8)  # type: ignore[union-attr]

    # -- persistence: Checkpointable ------------------------------------------------------------------
    checkpoint_normalization = True

    def checkpoint_data(self) -> CheckpointData:
        """Settings, the network's weights and the image normalisation."""
        self._need()
        assert self.net is not None and self.norm is not None
        return CheckpointData({"config": dataclasses.asdict(self.config)}, self.net.state_dict(), self.norm.to_dict())

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> VAE:
        """The normalisation's frame shape builds the network, whose weights must then match exactly."""
        d = checkpoint.directory
        vae = cls(checkpoint.settings(VAEConfig))
        vae.norm = FeatureNormalizer.from_dict(checkpoint.normalization, str(d / NORMALIZATION_FILE))
        vae.net = _VAENet(vae.config, vae.norm.in_shape)
        load_state_strict(vae.net, checkpoint.tensors, f"VAE checkpoint {d}")
        vae.net.eval()
        return vae


class VAEStateEncoder:
    """``StateEncoder`` for the composer: planning state = VAE latent mean of ``observation[key]``."""

    def __init__(self, vae: VAE, key: str) -> None:
        self.vae, self.key = vae, key

    def encode(self, observation: Any) -> np.ndarray:
        if not isinstance(observation, dict) or self.key not in observation:
            raise KeyError(f"VAEStateEncoder expects a dict observation with image key {self.key!r}")
        return self.vae.encode(np.asarray(observation[self.key])[None])[0]
