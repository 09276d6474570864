"""Mixture Density Network tail (Bishop 1994): a diagonal Gaussian mixture over a D-dim target.

Shapes: B batch, K mixtures, D target dims. Parameters are logits (B, K), means (B, K, D) and
log-scales (B, K, D).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class MixtureParams:
    """Mixture parameters: ``logits`` (B, K), ``means`` (B, K, D), ``log_scales`` (B, K, D)."""

    logits: torch.Tensor
    means: torch.Tensor
    log_scales: torch.Tensor

    @property
    def weights(self) -> torch.Tensor:
        """tensor, shape (B, K): mixture weights (softmax of logits)."""
        return torch.softmax(self.logits, dim=-1)

    @property
    def scales(self) -> torch.Tensor:
        """tensor, shape (B, K, D): standard deviations."""
        return self.log_scales.exp()


class MDNHead(nn.Module):
    """Linear map from features (B, F) to a K-component diagonal Gaussian mixture over D dims.

    Args:
        in_dim: F.
        out_dim: D.
        n_mixtures: K (thesis: 24).
        min_log_scale / max_log_scale: clamp of log σ, keeping the NLL finite on near-duplicate targets.
    """

    def __init__(
        self, in_dim: int, out_dim: int, n_mixtures: int = 24, min_log_scale: float = -6.0, max_log_scale: float = 3.0
    ) -> None:
        super().__init__()
        if n_mixtures < 1:
            raise ValueError(f"n_mixtures must be >= 1, got {n_mixtures}")
        self.k, self.d = n_mixtures, out_dim
        self.lo, self.hi = min_log_scale, max_log_scale
        self.fc = nn.Linear(in_dim, n_mixtures * (1 + 2 * out_dim))

    def forward(self, h: torch.Tensor) -> MixtureParams:
        out = self.fc(h)
        k, d = self.k, self.d
        logits = out[:, :k]
        means = out[:, k : k + k * d].view(-1, k, d)
        log_scales = out[:, k + k * d :].view(-1, k, d).clamp(self.lo, self.hi)
        return MixtureParams(logits, means, log_scales)


def mdn_log_prob(p: MixtureParams, target: torch.Tensor, normalized: bool = True) -> torch.Tensor:
    """log p(target), target (B, D) → (B,); ``normalized=False`` leaves out the constant −D/2·log 2π (the
    same gradients; the latent dynamics' losses were always reported without it)."""
    z = (target[:, None, :] - p.means) / p.log_scales.exp()
    comp = -0.5 * z**2 - p.log_scales
    if normalized:
        comp = comp - 0.5 * math.log(2 * math.pi)
    return torch.logsumexp(torch.log_softmax(p.logits, -1) + comp.sum(-1), dim=-1)  # over K of (B, K)


def mdn_nll(p: MixtureParams, target: torch.Tensor, normalized: bool = True) -> torch.Tensor:
    """Negative log-likelihood per sample, target (B, D) → (B,) (``normalized``: see :func:`mdn_log_prob`)."""
    return -mdn_log_prob(p, target, normalized)


def mdn_mean(p: MixtureParams) -> torch.Tensor:
    """Mixture mean, (B, D)."""
    return (p.weights[..., None] * p.means).sum(1)


def mdn_mode_mean(p: MixtureParams) -> torch.Tensor:
    """Mean of the most probable component, (B, D): a deterministic action that avoids mode averaging."""
    idx = p.logits.argmax(-1)
    return p.means[torch.arange(p.means.shape[0]), idx]


def mdn_sample(p: MixtureParams, n_samples: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Draw samples, (B, n_samples, D)."""
    b, _k, d = p.means.shape
    comp = torch.multinomial(p.weights, n_samples, replacement=True, generator=generator)  # (B, n)
    rows = torch.arange(b)[:, None]
    mu, sd = p.means[rows, comp], p.log_scales.exp()[rows, comp]
    eps = torch.randn(b, n_samples, d, generator=generator, dtype=mu.dtype)
    return mu + sd * eps
