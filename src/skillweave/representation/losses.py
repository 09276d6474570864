"""Loss terms shared by the VAEs: reparameterisation, the Gaussian KL, and the structural image loss that
stands in for the thesis's VGG19 perceptual loss (§5.4; no pretrained weights can be downloaded here).

Why SSIM + image gradients for the perceptual term: a pixel L2 likelihood alone is minimised by a blurred
mean image (the VAE's posterior uncertainty becomes blur), which is what VGG feature matching counters —
early VGG features respond to local contrast and edges. SSIM compares local means, variances and
covariances over small windows, so a blurred reconstruction (lower local variance, lower covariance) is
penalised even when its pixel error is small; the gradient term compares finite differences directly, so
edges must land where the original's are. Both are differentiable closed forms that need no training data
or weights, cost a few convolutions at 64 px, and are deterministic.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def reparameterize(mu: torch.Tensor, logvar: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """z = μ + ε·exp(½ log σ²), ε ~ N(0, I) drawn from ``generator`` (global RNG when None); shapes (B, d)."""
    eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
    return mu + eps * (0.5 * logvar).exp()


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(μ, σ²) ‖ N(0, 1)) per latent dimension, shape (B, d) (callers sum or average it)."""
    return -0.5 * (1 + logvar - mu**2 - logvar.exp())


def _gaussian_window(size: int, sigma: float, channels: int, dtype: torch.dtype) -> torch.Tensor:
    x = torch.arange(size, dtype=dtype) - (size - 1) / 2
    g = torch.exp(-0.5 * (x / sigma) ** 2)
    g = g / g.sum()
    return (g[:, None] * g[None, :]).expand(channels, 1, size, size).contiguous()


def ssim(x: torch.Tensor, y: torch.Tensor, window: int = 7, sigma: float = 1.5) -> torch.Tensor:
    """Mean structural similarity per image of x, y (B, C, H, W) in [0, 1] → (B,) (1: identical).

    Gaussian-windowed SSIM of Wang et al. (2004) with their constants; the window is smaller than their
    11 px because the images are 64 px.
    """
    c = x.shape[1]
    w = _gaussian_window(window, sigma, c, x.dtype).to(x.device)
    pad = window // 2

    def blur(t: torch.Tensor) -> torch.Tensor:
        return F.conv2d(F.pad(t, (pad,) * 4, mode="reflect"), w, groups=c)

    mx, my = blur(x), blur(y)
    vx = blur(x * x) - mx * mx
    vy = blur(y * y) - my * my
    cxy = blur(x * y) - mx * my
    c1, c2 = 0.01**2, 0.03**2
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    return s.flatten(1).mean(1)


def gradient_difference(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Mean |∇x − ∇y| over horizontal and vertical finite differences, (B, C, H, W) → (B,)."""
    dx = (x[..., :, 1:] - x[..., :, :-1]) - (y[..., :, 1:] - y[..., :, :-1])
    dy = (x[..., 1:, :] - x[..., :-1, :]) - (y[..., 1:, :] - y[..., :-1, :])
    return 0.5 * (dx.abs().flatten(1).mean(1) + dy.abs().flatten(1).mean(1))


def structural_loss(
    x: torch.Tensor, y: torch.Tensor, ssim_weight: float = 1.0, gradient_weight: float = 1.0
) -> torch.Tensor:
    """The perceptual-loss substitute per image: w_s·(1 − SSIM) + w_g·gradient difference, (B,)."""
    out = torch.zeros(x.shape[0], dtype=x.dtype, device=x.device)
    if ssim_weight:
        out = out + ssim_weight * (1.0 - ssim(x, y))
    if gradient_weight:
        out = out + gradient_weight * gradient_difference(x, y)
    return out


def image_sharpness(images: torch.Tensor) -> torch.Tensor:
    """RMS finite difference per image, (B, C, H, W) → (B,). Blur lowers it (a mean *absolute* difference
    would not: smoothing an edge spreads the same total change over more pixels)."""
    dx = (images[..., :, 1:] - images[..., :, :-1]).pow(2).flatten(1).mean(1)
    dy = (images[..., 1:, :] - images[..., :-1, :]).pow(2).flatten(1).mean(1)
    return (0.5 * (dx + dy)).sqrt()
