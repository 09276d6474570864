"""ResNet-style convolutional VAE over camera images (thesis §5.4, Tables 6–7), scaled to two CPU cores.

Blocks (Table 6): ``ResDown`` — skip = Conv(AvgPool(x)); aug = Conv → BN → ReLU → AvgPool → Conv → BN;
out = ReLU(skip + aug). ``ResUp`` is the same with nearest-neighbour upsampling in place of the pooling.
Stacking (Table 7): the thesis takes 256 px images through 6 ResDowns (64 … 2048 channels) to 4×4, a
4×4 convolution to μ and log σ² (512 each), and back through 7 ResUps (the first ×4 from 1×1). Here the
defaults are 64 px images, 4 ResDowns (16, 32, 64, 128 channels) to 4×4, the same 4×4 convolution to a
512-d Gaussian latent, and 5 ResUps (×4 from 1×1, then ×2 four times) — the same structure with 16× fewer
pixels and 16× narrower blocks, so that fitting and fine-tuning inside the LfII loop fits two cores.

Loss per image, divided by the number of pixel values P:
    Σ (x − x̂)² / (2σ²) + β·KL(q(z|x) ‖ N(0, I)) + P·λ·[(1 − SSIM(x, x̂)) + |∇x − ∇x̂|]
with β = 0.1 as in the thesis; the bracket replaces the VGG19 feature loss (see ``losses``). Training is
Adam with a learning rate decaying linearly to zero ("linear loss decay", §5.4); :meth:`ImageVAE.fine_tune`
continues from the current weights (thesis: after each new trajectory).

Deterministic given ``config.seed`` and a fixed ``torch.get_num_threads()``.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from skillweave.core.validation import InvalidInputError
from skillweave.networks.checkpoint import (
    NORMALIZATION_FILE,
    Checkpoint,
    Checkpointable,
    CheckpointData,
    load_state_strict,
)
from skillweave.networks.normalization import FeatureNormalizer, images_to_unit, unit_to_images
from skillweave.networks.training import TrainReport, train_minibatch
from skillweave.representation.losses import gaussian_kl, reparameterize, structural_loss

KIND = "ImageVAE"


@dataclass(frozen=True)
class ImageVAEConfig:
    """Args:
    image_size: side of the square RGB input (a multiple of 2**len(widths) with a 4×4 bottom).
    widths: output channels of the ResDowns (the decoder mirrors them).
    latent_dim: d of the Gaussian latent (thesis 512).
    beta: weight of the KL term (thesis 0.1).
    recon_sigma: pixel σ of the Gaussian reconstruction likelihood.
    perceptual_weight: λ of the structural term (0: plain β-VAE).
    saturation_weight: w of the pixel term's per-pixel weight 1 + w·saturation(x) (HSV saturation of the
        target pixel, 0–1). A small coloured part on a large uncoloured table costs a plain pixel likelihood
        little to blur into the table's colour; the weight makes its pixels count (0: unweighted).
    epochs / batch_size / lr / weight_decay: the first fit (thesis: 100 epochs).
    seed: weight initialisation, shuffling and reparameterisation noise.
    """

    image_size: int = 64
    widths: tuple[int, ...] = (16, 32, 64, 128)
    latent_dim: int = 512
    beta: float = 0.1
    recon_sigma: float = 0.1
    perceptual_weight: float = 1.0
    saturation_weight: float = 0.0
    epochs: int = 100
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "widths", tuple(int(w) for w in self.widths))
        if not self.widths or any(w < 2 for w in self.widths):
            raise InvalidInputError(f"ImageVAEConfig.widths must be >= 2 channels each, got {self.widths}")
        if self.image_size != 4 * 2 ** len(self.widths):
            raise InvalidInputError(
                f"ImageVAEConfig: image_size {self.image_size} must be 4·2^len(widths) = {4 * 2 ** len(self.widths)}"
                " (the ResDowns halve it down to 4×4)"
            )
        if (self.latent_dim < 1 or self.beta < 0 or self.recon_sigma <= 0 or self.perceptual_weight < 0
                or self.saturation_weight < 0):
            raise InvalidInputError("ImageVAEConfig: need latent_dim >= 1, beta >= 0, recon_sigma > 0, "
                                    "perceptual_weight >= 0, saturation_weight >= 0")


class ResDown(nn.Module):
    """Table 6, residual down block: (B, c_in, H, W) → (B, c_out, H/2, W/2)."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        mid = max(c_out // 2, 1)
        self.conv1 = nn.Conv2d(c_in, mid, 3, 1, 1)
        self.bn1 = nn.BatchNorm2d(mid)
        self.conv2 = nn.Conv2d(mid, c_out, 3, 1, 1)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.skip = nn.Conv2d(c_in, c_out, 3, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skip = self.skip(F.avg_pool2d(x, 2))
        aug = F.avg_pool2d(F.relu(self.bn1(self.conv1(x))), 2)
        return F.relu(self.bn2(self.conv2(aug)) + skip)


class ResUp(nn.Module):
    """Table 6, residual up block: (B, c_in, H, W) → (B, c_out, s·H, s·W).

    The middle width is c_out (= c_in/2 in the mirrored blocks, as in Table 6). ``from_vector`` marks the
    first block, whose input is the 1×1 latent: there a 3×3 kernel only sees zero padding around one
    value, so it uses 1×1 kernels before the upsampling — the same map at 1/9 of the cost.
    """

    def __init__(self, c_in: int, c_out: int, scale: int = 2, from_vector: bool = False) -> None:
        super().__init__()
        k = 1 if from_vector else 3
        self.scale = scale
        self.conv1 = nn.Conv2d(c_in, c_out, k, 1, k // 2)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.skip = nn.Conv2d(c_in, c_out, k, 1, k // 2)
        self.skip_first = from_vector

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.skip_first:  # 1×1 kernels commute with nearest upsampling: apply them at 1×1
            skip = F.interpolate(self.skip(x), scale_factor=self.scale, mode="nearest")
        else:
            skip = self.skip(F.interpolate(x, scale_factor=self.scale, mode="nearest"))
        aug = F.interpolate(F.relu(self.bn1(self.conv1(x))), scale_factor=self.scale, mode="nearest")
        return F.relu(self.bn2(self.conv2(aug)) + skip)


class _ResVAENet(nn.Module):
    def __init__(self, cfg: ImageVAEConfig) -> None:
        super().__init__()
        w = cfg.widths
        self.encoder = nn.Sequential(*[ResDown(a, b) for a, b in zip((3, *w[:-1]), w)])
        self.mu = nn.Conv2d(w[-1], cfg.latent_dim, 4)
        self.logvar = nn.Conv2d(w[-1], cfg.latent_dim, 4)
        ups = [ResUp(cfg.latent_dim, w[-1], scale=4, from_vector=True)]
        ups += [ResUp(a, b) for a, b in zip(w[::-1], (*w[-2::-1], max(w[0] // 2, 2)))]
        self.decoder_blocks = nn.Sequential(*ups)
        self.out = nn.Conv2d(max(w[0] // 2, 2), 3, 3, 1, 1)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.encoder(x)
        return self.mu(h).flatten(1), self.logvar(h).flatten(1).clamp(-10, 5)

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.out(self.decoder_blocks(z[:, :, None, None])))


def pixel_weights(images: torch.Tensor, saturation_weight: float) -> torch.Tensor:
    """1 + w·saturation per pixel: unit images (N, 3, H, W) in [0, 1] → (N, 1, H, W)."""
    mx, mn = images.amax(1, keepdim=True), images.amin(1, keepdim=True)
    return 1.0 + saturation_weight * (mx - mn) / mx.clamp_min(1e-6)


@dataclass
class FitRecord:
    """One fit or fine-tune: images seen, epochs, wall and CPU seconds, images/s (wall), final loss."""

    n_images: int
    epochs: int
    seconds: float
    cpu_seconds: float
    images_per_s: float
    final_loss: float
    losses: list[float] = field(default_factory=list)


class FitCache:
    """First fits by (config, frames, epochs, seed): a repeated :meth:`ImageVAE.fit` copies the stored result
    (e.g. runs that share their first demonstrations, which train the same weights)."""

    def __init__(self) -> None:
        self._store: dict[str, tuple[Any, ...]] = {}

    @staticmethod
    def key(config: ImageVAEConfig, images: np.ndarray, epochs: int, seed: int) -> str:
        h = hashlib.sha256(repr((config, images.shape, epochs, seed)).encode())
        h.update(np.ascontiguousarray(images).tobytes())
        return h.hexdigest()

    def get(self, key: str) -> tuple[Any, ...] | None:
        hit = self._store.get(key)
        return copy.deepcopy(hit) if hit is not None else None

    def put(self, key: str, value: tuple[Any, ...]) -> None:
        self._store[key] = copy.deepcopy(value)


class ImageVAE(Checkpointable, kind=KIND):
    """:meth:`fit` on frames (N, H, W, 3) uint8, :meth:`fine_tune` on more, :meth:`encode` → (N, d) latent
    means, :meth:`decode` latents → images; :meth:`save` / :meth:`load` as ``config.json`` +
    ``model.safetensors`` + ``normalization.json``. With a :class:`FitCache`, a first fit on frames it has
    seen (same config, epochs and seed) is copied instead of recomputed."""

    def __init__(self, config: ImageVAEConfig | None = None, fit_cache: FitCache | None = None) -> None:
        self.config = config or ImageVAEConfig()
        self.fit_cache = fit_cache
        self.net: _ResVAENet | None = None
        self.norm: FeatureNormalizer | None = None
        self.history: list[FitRecord] = []
        self._n_fits = 0

    @property
    def latent_dim(self) -> int:
        return self.config.latent_dim

    def _need(self) -> tuple[_ResVAENet, FeatureNormalizer]:
        if self.net is None or self.norm is None:
            raise RuntimeError("the ImageVAE is not trained; call fit() or load()")
        return self.net, self.norm

    def _check_images(self, images: np.ndarray, what: str) -> np.ndarray:
        x = np.asarray(images)
        s = self.config.image_size
        if x.ndim != 4 or x.shape[1:] != (s, s, 3):
            raise InvalidInputError(f"{what}: expected images (N, {s}, {s}, 3), got {x.shape}")
        if len(x) < 2:
            raise InvalidInputError(f"{what}: need at least 2 frames, got {len(x)}")
        return x

    def fit(self, images: np.ndarray, epochs: int | None = None, seed: int | None = None) -> FitRecord:
        """First fit from fresh weights on frames (N, H, W, 3); ``epochs``/``seed`` default to the config."""
        x = self._check_images(images, "ImageVAE.fit")
        seed = self.config.seed if seed is None else seed
        epochs = self.config.epochs if epochs is None else epochs
        key = FitCache.key(self.config, x, epochs, seed) if self.fit_cache is not None else ""
        hit = self.fit_cache.get(key) if self.fit_cache is not None else None
        if hit is not None:
            self.net, self.norm, self.history, self._n_fits = hit
            return self.history[-1]
        torch.manual_seed(seed)
        self.norm = FeatureNormalizer.fit(x, "ImageVAE images")
        self.net = _ResVAENet(self.config)
        # Start the output at the mean colour: Adam moves a bias by ~lr per step, so a light background
        # (logit ≈ 3.5) would otherwise take thousands of steps to reach from the sigmoid's 0.5.
        mean = images_to_unit(x).mean(dim=(0, 2, 3)).clamp(0.02, 0.98)
        with torch.no_grad():
            self.net.out.bias.copy_(torch.log(mean / (1 - mean)))
        self.history, self._n_fits = [], 0
        record = self._train(x, epochs, seed)
        if self.fit_cache is not None:
            self.fit_cache.put(key, (self.net, self.norm, self.history, self._n_fits))
        return record

    def fine_tune(self, images: np.ndarray, epochs: int, seed: int | None = None) -> FitRecord:
        """Continue training the current weights on frames (N, H, W, 3) (normalisation kept from :meth:`fit`)."""
        self._need()
        x = self._check_images(images, "ImageVAE.fine_tune")
        return self._train(x, epochs, self.config.seed + 7919 * self._n_fits if seed is None else seed)

    def _train(self, images: np.ndarray, epochs: int, seed: int) -> FitRecord:
        net, norm = self._need()
        cfg = self.config
        norm.check(images, "ImageVAE images")
        x, target = norm.transform(images), images_to_unit(images)
        n_pix = target[0].numel()
        weight = pixel_weights(target, cfg.saturation_weight) if cfg.saturation_weight else None
        gen = torch.Generator().manual_seed(seed + 1)
        steps = max(1, epochs * -(-len(x) // cfg.batch_size))

        def loss(idx: torch.Tensor) -> torch.Tensor:
            mu, logvar = net.encode(x[idx])
            recon = net.decode(reparameterize(mu, logvar, gen))
            t = target[idx]
            err = (recon - t) ** 2 if weight is None else (recon - t) ** 2 * weight[idx]
            rec = err.flatten(1).sum(1) * (0.5 / cfg.recon_sigma**2)
            kl = gaussian_kl(mu, logvar).sum(1)
            per = rec + cfg.beta * kl
            if cfg.perceptual_weight:
                per = per + n_pix * cfg.perceptual_weight * structural_loss(recon, t)
            return per.mean() / n_pix

        t0, c0 = time.perf_counter(), time.process_time()
        report: TrainReport = train_minibatch(
            [net],
            loss,
            len(x),
            epochs=epochs,
            batch_size=cfg.batch_size,
            lr=cfg.lr,
            weight_decay=cfg.weight_decay,
            seed=seed,
            lr_decay_steps=steps,
            desc=KIND,
        )
        wall = time.perf_counter() - t0
        rec = FitRecord(
            n_images=len(x),
            epochs=epochs,
            seconds=wall,
            cpu_seconds=time.process_time() - c0,
            images_per_s=len(x) * epochs / max(wall, 1e-9),
            final_loss=report.train_loss[-1] if report.train_loss else float("nan"),
            losses=report.train_loss,
        )
        self.history.append(rec)
        self._n_fits += 1
        return rec

    @torch.no_grad()
    def encode(self, images: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """Latent means, (N, H, W, 3) → (N, d) float64."""
        net, norm = self._need()
        x = norm.transform(norm.check(np.asarray(images), "ImageVAE images"))
        net.eval()
        out = [net.encode(x[i : i + batch_size])[0] for i in range(0, len(x), batch_size)]
        return torch.cat(out).double().numpy() if out else np.zeros((0, self.latent_dim))

    @torch.no_grad()
    def decode(self, latents: np.ndarray, batch_size: int = 256) -> np.ndarray:
        """Images, (N, d) → (N, H, W, 3) uint8."""
        net, norm = self._need()
        z = np.asarray(latents, dtype=np.float32)
        if z.ndim != 2 or z.shape[1] != self.latent_dim:
            raise InvalidInputError(f"ImageVAE.decode needs latents (N, {self.latent_dim}), got {z.shape}")
        net.eval()
        t = torch.from_numpy(z)
        out = [net.decode(t[i : i + batch_size]) for i in range(0, len(t), batch_size)]
        return unit_to_images(torch.cat(out)) if out else np.zeros((0, *norm.frame_shape), np.uint8)

    def reconstruct(self, images: np.ndarray) -> np.ndarray:
        """decode(encode(images)), (N, H, W, 3) uint8 → same shape."""
        return self.decode(self.encode(images))

    # -- persistence: Checkpointable ------------------------------------------------------------------
    checkpoint_normalization = True

    def checkpoint_data(self) -> CheckpointData:
        """Settings and the number of fits so far, the network's weights, the image normalisation."""
        net, norm = self._need()
        return CheckpointData({"config": dataclasses.asdict(self.config), "n_fits": self._n_fits},
                              net.state_dict(), norm.to_dict())

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> ImageVAE:
        """A config that does not match the weights or the normalisation's frame shape is an
        :class:`InvalidInputError` naming the file."""
        d = checkpoint.directory
        cfg = checkpoint.settings(ImageVAEConfig)
        n_fits = checkpoint.config.get("n_fits", 0)
        if not isinstance(n_fits, int) or isinstance(n_fits, bool) or n_fits < 0:
            raise InvalidInputError(f"{checkpoint.config_file}: setting 'n_fits' of an ImageVAE must be an int >= 0, "
                                    f"got {n_fits!r}")
        vae = cls(cfg)
        vae.norm = FeatureNormalizer.from_dict(checkpoint.normalization, str(d / NORMALIZATION_FILE))
        want = (cfg.image_size, cfg.image_size, 3)
        if vae.norm.frame_shape != want:
            raise InvalidInputError(
                f"{d / NORMALIZATION_FILE}: frame_shape {list(vae.norm.frame_shape)} does not match "
                f"config.json image_size {cfg.image_size} (expected {list(want)})"
            )
        vae.net = _ResVAENet(cfg)
        load_state_strict(vae.net, checkpoint.tensors, f"ImageVAE checkpoint {d}")
        vae.net.eval()
        vae._n_fits = n_fits
        return vae
