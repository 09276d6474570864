"""Per-skill latent forward dynamics D_ω: an MLP predicting a Gaussian (K=1) or Gaussian-mixture (K>1)
distribution over s_{t+1} − s_t from s_t (thesis §3.3.3, "Forward Dynamics MDN").

Inference runs in NumPy float32: :meth:`MLPDynamics.sample_many` stacks the weights of several skills'
models (same ``batch_key``) and evaluates all skills × samples with one batched matmul per layer per
step, which keeps a composer decision with learned models in the millisecond range. Training uses torch
on the same parameters; optionally the predicted mean is rendered with the shared VAE decoder and
compared with the real next frame, which keeps the predicted latents decodable.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from skillweave.core.validation import InvalidInputError, check_finite
from skillweave.dynamics.stacking import stacked
from skillweave.networks.checkpoint import Checkpoint, Checkpointable, CheckpointData
from skillweave.networks.mdn import MixtureParams, mdn_mean, mdn_nll
from skillweave.networks.training import TrainReport, train_minibatch

LOG_STD_MIN, LOG_STD_MAX = -7.0, 2.0


@dataclass
class DynamicsTrainConfig:
    """Training settings of :meth:`MLPDynamics.fit` (thesis: Adam, wd 1e-6, batch 120).

    Args:
        decoder_weight: weight of the rendering loss through the shared decoder (0 disables it).
        recon_sigma: pixel σ of that loss.
    """

    epochs: int = 300
    batch_size: int = 120
    lr: float = 1e-3
    weight_decay: float = 1e-6
    decoder_weight: float = 0.0
    recon_sigma: float = 0.1
    val_fraction: float = 0.1
    patience: int | None = None
    seed: int = 0


class MLPDynamics(Checkpointable, kind="MLPDynamics"):
    """Learned stochastic forward model over d-dim planning states; implements ``BatchableDynamics``.

    Random initialisation by default (useful for benchmarks); :meth:`fit` trains it on one skill's own
    transitions.

    Args:
        latent_dim: d.
        hidden: width of the hidden layers.
        n_layers: number of hidden layers (tanh).
        n_mixtures: K; 1 is a diagonal Gaussian, >1 an MDN.
        seed: initialisation seed.
    """

    def __init__(
        self, latent_dim: int, hidden: int = 64, n_layers: int = 2, n_mixtures: int = 1, seed: int = 0
    ) -> None:
        if latent_dim < 1 or hidden < 1 or n_layers < 1 or n_mixtures < 1:
            raise InvalidInputError("MLPDynamics needs latent_dim, hidden, n_layers, n_mixtures >= 1")
        self.latent_dim, self.hidden, self.n_layers, self.n_mixtures = latent_dim, hidden, n_layers, n_mixtures
        rng = np.random.default_rng(seed)
        d, k = latent_dim, n_mixtures
        sizes = [d] + [hidden] * n_layers + [k * (1 + 2 * d)]
        self.weights: list[np.ndarray] = []
        self.biases: list[np.ndarray] = []
        for i, (a, b) in enumerate(itertools.pairwise(sizes)):
            scale = (1.0 if i < n_layers else 0.1) / np.sqrt(a)
            self.weights.append((rng.standard_normal((a, b)) * scale).astype(np.float32))
            self.biases.append(np.zeros(b, np.float32))
        self.in_mean = np.zeros(d, np.float32)
        self.in_std = np.ones(d, np.float32)
        self.out_scale = np.full(d, 0.1, np.float32)
        self.report: TrainReport | None = None

    # -- BatchableDynamics ------------------------------------------------------------------------------
    def _arrays(self) -> list[np.ndarray]:
        """What inference reads, in :func:`~skillweave.dynamics.stacking.stacked` order."""
        return [*self.weights, *self.biases, self.in_mean, self.in_std, self.out_scale]

    @property
    def batch_key(self) -> Any:
        return ("mlp", self.latent_dim, self.hidden, self.n_layers, self.n_mixtures)

    def sample(self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """states (B, d) → predicted s_{t+1..t+n}, shape (B, n_samples, n_steps, d)."""
        return type(self).sample_many([self], states, n_steps, n_samples, rng)[0]

    @classmethod
    def sample_many(
        cls,
        models: Sequence[MLPDynamics],
        states: np.ndarray,
        n_steps: int,
        n_samples: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """All models from the same start states: (B, d) → (n_models, B, n_samples, n_steps, d)."""
        if not models:
            raise InvalidInputError("sample_many needs at least one model")
        keys = {m.batch_key for m in models}
        if len(keys) != 1:
            raise InvalidInputError(f"sample_many needs models with one batch_key, got {sorted(map(str, keys))}")
        m0 = models[0]
        d, k = m0.latent_dim, m0.n_mixtures
        states = np.asarray(states, dtype=np.float32)
        if states.ndim != 2 or states.shape[1] != d:
            raise InvalidInputError(f"dynamics states must have shape (B, {d}), got {states.shape}")
        b, n_m = states.shape[0], len(models)
        n_l = len(m0.weights)
        arr = stacked("mlp", models, MLPDynamics._arrays)
        ws = arr[:n_l]  # (M, in, out)
        mean_in, std_in, scale = (a[:, None, :] for a in arr[2 * n_l :])
        n = b * n_samples
        # Every buffer of the roll-out is allocated once per call and written in place: the biases expanded to
        # (M, N, out) (a contiguous add is ~2x faster than a broadcast one at these sizes), one activation
        # buffer per layer, the noise term. Each operation is the one of the plain formulation, so the
        # draws and the arithmetic are unchanged bit for bit.
        bs = [np.broadcast_to(a[:, None, :], (n_m, n, a.shape[-1])).copy() for a in arr[n_l : 2 * n_l]]
        hs = [np.empty((n_m, n, w.shape[-1]), np.float32) for w in ws]
        h_in = np.empty((n_m, n, d), np.float32)
        step = np.empty((n_m, n, d), np.float32)
        out = np.empty((n_steps, n_m, n, d), np.float32)
        x = np.broadcast_to(np.repeat(states, n_samples, axis=0), (n_m, n, d))
        # With K = 1 nothing else is drawn between the steps' noise, and a Generator's float32 normals are one
        # stream whatever the call sizes: one call draws every step's noise.
        eps_all = rng.standard_normal((n_steps, n_m, n, d), dtype=np.float32) if k == 1 else None
        for t in range(n_steps):
            np.subtract(x, mean_in, out=h_in)
            h = np.divide(h_in, std_in, out=h_in)
            for i in range(n_l):
                h = np.matmul(h, ws[i], out=hs[i])
                h += bs[i]
                if i < n_l - 1:
                    np.tanh(h, out=h)
            if k == 1:
                mu, log_std = h[..., 1 : 1 + d], h[..., 1 + d :]
                eps = eps_all[t]  # type: ignore[index]
            else:
                logits = h[..., :k]
                comp = np.argmax(logits + rng.gumbel(size=logits.shape).astype(np.float32), axis=-1)  # (M, N)
                mus = h[..., k : k + k * d].reshape(n_m, n, k, d)
                lss = h[..., k + k * d :].reshape(n_m, n, k, d)
                sel = comp[..., None, None]
                mu = np.take_along_axis(mus, sel, axis=2)[:, :, 0]
                log_std = np.take_along_axis(lss, sel, axis=2)[:, :, 0]
                eps = rng.standard_normal((n_m, n, d), dtype=np.float32)
            # x + (mu + σ ε) · scale, evaluated in place into this step's slot
            np.maximum(log_std, LOG_STD_MIN, out=step)
            np.minimum(step, LOG_STD_MAX, out=step)
            np.exp(step, out=step)
            step *= eps
            step += mu
            step *= scale
            x = np.add(x, step, out=out[t])
        # (n_steps, M, B*S, d) → (M, B, S, n_steps, d)
        return out.transpose(1, 2, 0, 3).reshape(n_m, b, n_samples, n_steps, d).astype(np.float64)

    def predict_mean(self, states: np.ndarray) -> np.ndarray:
        """One-step expected next state, (N, d) → (N, d)."""
        x = np.asarray(states, np.float32)
        h = (x - self.in_mean) / self.in_std
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w + b
            if i < len(self.weights) - 1:
                h = np.tanh(h)
        d, k = self.latent_dim, self.n_mixtures
        if k == 1:
            mu = h[:, 1 : 1 + d]
        else:
            wts = np.exp(h[:, :k] - h[:, :k].max(1, keepdims=True))
            wts /= wts.sum(1, keepdims=True)
            mu = (wts[..., None] * h[:, k : k + k * d].reshape(-1, k, d)).sum(1)
        return (x + mu * self.out_scale).astype(np.float64)

    # -- training ---------------------------------------------------------------------------------------
    def fit(
        self,
        states: np.ndarray,
        next_states: np.ndarray,
        config: DynamicsTrainConfig | None = None,
        decoder: nn.Module | None = None,
        next_images: torch.Tensor | None = None,
        progress: bool = False,
    ) -> TrainReport:
        """Train on one skill's transitions s_t → s_{t+1}.

        Args:
            states / next_states: arrays, shape (N, d).
            config: training settings.
            decoder: the shared VAE decoder (frozen here), latents (B, d) → images (B, C, H, W) in [0, 1].
            next_images: real next frames as a tensor (N, C, H, W) in [0, 1], needed with ``decoder``.
        """
        cfg = config or DynamicsTrainConfig()
        s = check_finite(states, "dynamics states").astype(np.float32)
        s1 = check_finite(next_states, "dynamics next states").astype(np.float32)
        d = self.latent_dim
        if s.ndim != 2 or s.shape[1] != d or s1.shape != s.shape:
            raise InvalidInputError(
                f"dynamics transitions need states and next states of shape (N, {d}); got {s.shape} and {s1.shape}"
            )
        if len(s) < 2:
            raise InvalidInputError("MLPDynamics.fit needs at least 2 transitions")
        use_dec = decoder is not None and cfg.decoder_weight > 0
        if use_dec and (next_images is None or len(next_images) != len(s)):
            raise InvalidInputError("the decoder loss needs next_images with one frame per transition")
        self.in_mean, self.in_std = s.mean(0), np.maximum(s.std(0), 1e-3)
        self.out_scale = np.maximum((s1 - s).std(0), 1e-3).astype(np.float32)
        torch.manual_seed(cfg.seed)
        mod = _TorchMLP(self)
        x, y = torch.from_numpy(s), torch.from_numpy(s1)
        mean_in, std_in = torch.from_numpy(self.in_mean), torch.from_numpy(self.in_std)
        scale = torch.from_numpy(self.out_scale)
        k = self.n_mixtures
        if use_dec:
            assert decoder is not None
            decoder.eval()
            for p in decoder.parameters():
                p.requires_grad_(False)
        perm = torch.from_numpy(np.random.default_rng(cfg.seed).permutation(len(s)))
        n_val = round(cfg.val_fraction * len(s)) if cfg.patience is not None else 0
        val, train = perm[:n_val], perm[n_val:]

        def losses(rows: torch.Tensor) -> torch.Tensor:
            h = mod((x[rows] - mean_in) / std_in)
            target = (y[rows] - x[rows]) / scale
            # the output layout is MDNHead's (logits, means, log σ), so the mixture maths is networks.mdn's
            ls = h[:, k + k * d :].reshape(-1, k, d).clamp(LOG_STD_MIN, LOG_STD_MAX)
            p = MixtureParams(h[:, :k], h[:, k : k + k * d].reshape(-1, k, d), ls)
            loss = mdn_nll(p, target, normalized=False)
            if use_dec:
                pred = x[rows] + mdn_mean(p) * scale
                assert decoder is not None and next_images is not None
                rec = ((decoder(pred) - next_images[rows]) ** 2).flatten(1).mean(1) * (0.5 / cfg.recon_sigma**2)
                loss = loss + cfg.decoder_weight * rec
            return loss.mean()

        try:
            self.report = train_minibatch(
                [mod],
                lambda idx: losses(train[idx]),
                len(train),
                epochs=cfg.epochs,
                batch_size=cfg.batch_size,
                lr=cfg.lr,
                weight_decay=cfg.weight_decay,
                seed=cfg.seed,
                val_fn=(lambda: float(losses(val))) if n_val else None,
                patience=cfg.patience if n_val else None,
                desc="dynamics",
                progress=progress,
            )
        finally:
            if use_dec:
                assert decoder is not None
                for p in decoder.parameters():
                    p.requires_grad_(True)
        mod.export(self)
        return self.report

    # -- persistence: Checkpointable --------------------------------------------------------------------
    checkpoint_normalization = True

    def checkpoint_data(self) -> CheckpointData:
        """The sizes, the layers' weights and biases, and the input / output statistics (normalisation)."""
        # torch.tensor copies: arrays stacked for inference are read-only, which torch.from_numpy warns about
        t = {f"w{i}": torch.tensor(w) for i, w in enumerate(self.weights)}
        t |= {f"b{i}": torch.tensor(b) for i, b in enumerate(self.biases)}
        norm = {k: getattr(self, k).tolist() for k in ("in_mean", "in_std", "out_scale")}
        cfg = {"latent_dim": self.latent_dim, "hidden": self.hidden, "n_layers": self.n_layers,
               "n_mixtures": self.n_mixtures}
        return CheckpointData(cfg, t, norm)

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> MLPDynamics:
        """Every layer's shape and every statistic is checked against the sizes in ``config.json``."""
        m = checkpoint.settings(cls, key=None)
        m.weights = [checkpoint.tensor(f"w{i}", w.shape).numpy() for i, w in enumerate(m.weights)]
        m.biases = [checkpoint.tensor(f"b{i}", b.shape).numpy() for i, b in enumerate(m.biases)]
        # a (1,)-shaped statistic would broadcast over every dimension and silently mispredict
        d = m.latent_dim
        m.in_mean = checkpoint.stat("in_mean", d)
        m.in_std, m.out_scale = (checkpoint.stat(k, d, positive=True) for k in ("in_std", "out_scale"))
        return m


class _TorchMLP(nn.Module):
    """Torch view of an :class:`MLPDynamics`' parameters for training."""

    def __init__(self, m: MLPDynamics) -> None:
        super().__init__()
        self.layers = nn.ModuleList()
        for w, b in zip(m.weights, m.biases):
            lin = nn.Linear(*w.shape)
            with torch.no_grad():
                lin.weight.copy_(torch.from_numpy(w.T.copy()))
                lin.bias.copy_(torch.tensor(b))
            self.layers.append(lin)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        for i, lin in enumerate(self.layers):
            h = lin(h)
            if i < len(self.layers) - 1:
                h = torch.tanh(h)
        return h

    def export(self, m: MLPDynamics) -> None:
        m.weights = [lin.weight.detach().numpy().T.astype(np.float32).copy() for lin in self.layers]
        m.biases = [lin.bias.detach().numpy().astype(np.float32).copy() for lin in self.layers]
