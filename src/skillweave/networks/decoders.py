"""Decoders mapping latents back to observations (the VAE decoder shared by reconstruction and dynamics)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from skillweave.core.validation import InvalidInputError


class ConvDecoder(nn.Module):
    """Latent (B, d) → image (B, C, H, W) in [0, 1]: a linear layer to a (C0, H/8, W/8) map, then three
    4×4/2 transposed convs with batch norm and leaky ReLU, sigmoid output. H and W must be multiples of 8.

    Args:
        latent_dim: d.
        out_shape: (C, H, W).
        channels: channels of the map after the linear layer and after the first two upsamplings.
    """

    def __init__(self, latent_dim: int, out_shape: Sequence[int], channels: Sequence[int] = (64, 32, 16)) -> None:
        super().__init__()
        c, h, w = (int(s) for s in out_shape)
        if h % 8 or w % 8:
            raise InvalidInputError(f"ConvDecoder needs H and W divisible by 8, got {(h, w)}")
        self.start = (channels[0], h // 8, w // 8)
        self.fc = nn.Linear(latent_dim, int(math.prod(self.start)))
        ups: list[nn.Module] = []
        cin = channels[0]
        for cout in (*channels[1:], None):
            if cout is None:
                ups.append(nn.ConvTranspose2d(cin, c, 4, 2, 1))
            else:
                ups += [nn.ConvTranspose2d(cin, cout, 4, 2, 1), nn.BatchNorm2d(cout), nn.LeakyReLU(0.2)]
                cin = cout
        self.up = nn.Sequential(*ups)
        self.out_shape = (c, h, w)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        x = torch.nn.functional.leaky_relu(self.fc(z), 0.2).view(-1, *self.start)
        return torch.sigmoid(self.up(x))


class BroadcastDecoder(nn.Module):
    """Spatial broadcast decoder (Watters et al. 2019): the latent is tiled over the pixel grid with
    x/y coordinate channels and a per-pixel MLP (1×1 convs) renders each pixel. Rendering objects at
    positions stored in the latent is easy for it, so VAEs over object layouts train in few steps.

    Args:
        latent_dim: d.
        out_shape: (C, H, W).
        hidden: widths of the per-pixel layers.
    """

    def __init__(self, latent_dim: int, out_shape: Sequence[int], hidden: Sequence[int] = (64, 64)) -> None:
        super().__init__()
        c, h, w = (int(s) for s in out_shape)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        self.register_buffer("coords", torch.stack([xs, ys])[None], persistent=False)
        layers: list[nn.Module] = []
        cin = latent_dim + 2
        for hd in hidden:
            layers += [nn.Conv2d(cin, hd, 1), nn.LeakyReLU(0.2)]
            cin = hd
        layers.append(nn.Conv2d(cin, c, 1))
        self.net = nn.Sequential(*layers)
        self.out_shape = (c, h, w)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        b = z.shape[0]
        _, h, w = self.out_shape
        grid = torch.cat([z[:, :, None, None].expand(b, z.shape[1], h, w), self.coords.expand(b, 2, h, w)], 1)
        return torch.sigmoid(self.net(grid))


def make_decoder(kind: str, latent_dim: int, out_shape: Sequence[int]) -> nn.Module:
    """``"conv"`` (:class:`ConvDecoder`) or ``"broadcast"`` (:class:`BroadcastDecoder`) image decoder."""
    if kind == "conv":
        return ConvDecoder(latent_dim, out_shape)
    if kind == "broadcast":
        return BroadcastDecoder(latent_dim, out_shape)
    raise InvalidInputError(f"unknown decoder kind {kind!r}; use 'conv' or 'broadcast'")


class MLPDecoder(nn.Module):
    """Latent (B, d) → vector (B, *out_shape) with an MLP (no output squashing)."""

    def __init__(self, latent_dim: int, out_shape: Sequence[int], hidden: Sequence[int] = (128, 128)) -> None:
        super().__init__()
        self.out_shape = tuple(int(s) for s in out_shape)
        layers: list[nn.Module] = []
        d = latent_dim
        for hdim in hidden:
            layers += [nn.Linear(d, hdim), nn.LeakyReLU(0.2)]
            d = hdim
        layers.append(nn.Linear(d, int(math.prod(self.out_shape))))
        self.net = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.net(z).view(-1, *self.out_shape)
