"""Encoder heads: the thesis's small conv head, ResNet-18/50-style heads (defined here, no torchvision,
no pretrained weights) and an MLP head.

Image inputs are float tensors, shape (B, C, H, W); vector inputs are shape (B, D). Every encoder maps
to features, shape (B, out_dim), and exposes ``out_dim``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from skillweave.core.validation import InvalidInputError

ENCODER_KINDS = ("small", "resnet18", "resnet50", "mlp")


class SmallConvEncoder(nn.Module):
    """The thesis's small head (§3.5.2): 5 conv layers of 4×4 filters, batch norm, leaky ReLU.

    The thesis uses stride 1 on 128×128 inputs. With ``strided=True`` (default) each of the first four
    layers uses stride 2 (padding 1, so each halves H and W) while the map is at least 8 px, because at
    stride 1 the 64×64 training target of the issue (< 2 min on 2 cores) is out of reach on CPU; the last
    layer keeps stride 1. The final map is flattened (``pool="flatten"``, default: keeps *where* things
    are, which a VAE over object positions needs) or global-average-pooled (``pool="mean"``), then a
    linear layer maps to ``out_dim``.

    Args:
        in_shape: (C, H, W).
        out_dim: feature size.
        channels: output channels of the 5 conv layers.
        strided: see above; ``False`` is the thesis's stride-1 head.
        pool: ``"flatten"`` or ``"mean"``.
    """

    def __init__(
        self,
        in_shape: Sequence[int],
        out_dim: int,
        channels: Sequence[int] = (16, 32, 64, 64, 64),
        strided: bool = True,
        pool: str = "flatten",
    ) -> None:
        super().__init__()
        if pool not in ("flatten", "mean"):
            raise InvalidInputError(f"pool must be 'flatten' or 'mean', got {pool!r}")
        if len(in_shape) != 3:
            raise InvalidInputError(f"SmallConvEncoder needs in_shape (C, H, W), got {tuple(in_shape)}")
        if len(channels) != 5:
            raise InvalidInputError(f"the small head has 5 conv layers; got {len(channels)} channel sizes")
        c, h, w = in_shape
        layers: list[nn.Module] = []
        size = min(h, w)
        for i, out_c in enumerate(channels):
            stride = 2 if strided and i < 4 and size >= 8 else 1
            # k=4, p=1: stride 2 halves the map exactly; stride 1 shrinks it by one pixel.
            layers += [nn.Conv2d(c, out_c, 4, stride, 1, bias=False), nn.BatchNorm2d(out_c), nn.LeakyReLU(0.2)]
            size = size // 2 if stride == 2 else size - 1
            if size < 1:
                raise InvalidInputError(f"input {tuple(in_shape)} is too small for the 5-layer small head")
            c = out_c
        self.conv = nn.Sequential(*layers)
        self.pool = pool
        final = c * (size * size if pool == "flatten" else 1)
        self.fc = nn.Linear(final, out_dim)
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.conv(x)
        return self.fc(h.flatten(1) if self.pool == "flatten" else h.mean(dim=(2, 3)))


class _BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, in_c: int, c: int, stride: int) -> None:
        super().__init__()
        self.c1 = nn.Conv2d(in_c, c, 3, stride, 1, bias=False)
        self.b1 = nn.BatchNorm2d(c)
        self.c2 = nn.Conv2d(c, c, 3, 1, 1, bias=False)
        self.b2 = nn.BatchNorm2d(c)
        self.short = _shortcut(in_c, c, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.b1(self.c1(x)))
        return torch.relu(self.b2(self.c2(y)) + self.short(x))


class _Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, in_c: int, c: int, stride: int) -> None:
        super().__init__()
        out = c * 4
        self.c1 = nn.Conv2d(in_c, c, 1, bias=False)
        self.b1 = nn.BatchNorm2d(c)
        self.c2 = nn.Conv2d(c, c, 3, stride, 1, bias=False)
        self.b2 = nn.BatchNorm2d(c)
        self.c3 = nn.Conv2d(c, out, 1, bias=False)
        self.b3 = nn.BatchNorm2d(out)
        self.short = _shortcut(in_c, out, stride)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.b1(self.c1(x)))
        y = torch.relu(self.b2(self.c2(y)))
        return torch.relu(self.b3(self.c3(y)) + self.short(x))


def _shortcut(in_c: int, out_c: int, stride: int) -> nn.Module:
    if stride == 1 and in_c == out_c:
        return nn.Identity()
    return nn.Sequential(nn.Conv2d(in_c, out_c, 1, stride, bias=False), nn.BatchNorm2d(out_c))


class ResNetEncoder(nn.Module):
    """ResNet-style head (He et al. 2016) with 4 stages of residual blocks, randomly initialised.

    ResNet-18 uses basic blocks (2, 2, 2, 2); ResNet-50 uses bottlenecks (3, 4, 6, 3). For inputs of at
    least 96 px the stem is the original 7×7/2 conv + 3×3/2 max-pool; smaller inputs use a 3×3/1 stem
    so that 32-64 px images keep spatial detail. ``width`` is the first stage's channels (64 in the paper).

    Args:
        in_shape: (C, H, W).
        out_dim: feature size.
        depth: 18 or 50.
        width: base channel count.
    """

    def __init__(self, in_shape: Sequence[int], out_dim: int, depth: int = 18, width: int = 64) -> None:
        super().__init__()
        if len(in_shape) != 3:
            raise InvalidInputError(f"ResNetEncoder needs in_shape (C, H, W), got {tuple(in_shape)}")
        if depth == 18:
            block, counts = _BasicBlock, (2, 2, 2, 2)
        elif depth == 50:
            block, counts = _Bottleneck, (3, 4, 6, 3)
        else:
            raise InvalidInputError(f"ResNet depth must be 18 or 50, got {depth}")
        c, h, w = in_shape
        if min(h, w) >= 96:
            stem: list[nn.Module] = [
                nn.Conv2d(c, width, 7, 2, 3, bias=False),
                nn.BatchNorm2d(width),
                nn.ReLU(),
                nn.MaxPool2d(3, 2, 1),
            ]
        else:
            stem = [nn.Conv2d(c, width, 3, 1, 1, bias=False), nn.BatchNorm2d(width), nn.ReLU()]
        layers: list[nn.Module] = list(stem)
        in_c = width
        for stage, n in enumerate(counts):
            cc = width * 2**stage
            for i in range(n):
                layers.append(block(in_c, cc, 2 if (i == 0 and stage > 0) else 1))
                in_c = cc * block.expansion
        self.body = nn.Sequential(*layers)
        self.fc = nn.Linear(in_c, out_dim)
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.body(x).mean(dim=(2, 3)))


class MLPEncoder(nn.Module):
    """MLP head for vector features: Linear → LeakyReLU per hidden layer, then Linear to ``out_dim``.

    Args:
        in_shape: (D,) or any shape; inputs are flattened to prod(in_shape).
        out_dim: feature size.
        hidden: hidden layer widths.
    """

    def __init__(self, in_shape: Sequence[int], out_dim: int, hidden: Sequence[int] = (128, 128)) -> None:
        super().__init__()
        d = int(math.prod(in_shape))
        layers: list[nn.Module] = []
        for hdim in hidden:
            layers += [nn.Linear(d, hdim), nn.LeakyReLU(0.2)]
            d = hdim
        layers.append(nn.Linear(d, out_dim))
        self.net = nn.Sequential(*layers)
        self.out_dim = out_dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.flatten(1))


def make_encoder(kind: str, in_shape: Sequence[int], out_dim: int, **kwargs: object) -> nn.Module:
    """Build an encoder head.

    Args:
        kind: ``"small"`` | ``"resnet18"`` | ``"resnet50"`` (images, in_shape (C, H, W)) or ``"mlp"``.
        in_shape: per-sample input shape.
        out_dim: feature size.
        kwargs: passed to the head (``channels``/``strided``, ``width``, ``hidden``).
    """
    in_shape = tuple(int(s) for s in in_shape)
    if kind == "small":
        return SmallConvEncoder(in_shape, out_dim, **kwargs)  # type: ignore[arg-type]
    if kind == "resnet18":
        return ResNetEncoder(in_shape, out_dim, depth=18, **kwargs)  # type: ignore[arg-type]
    if kind == "resnet50":
        return ResNetEncoder(in_shape, out_dim, depth=50, **kwargs)  # type: ignore[arg-type]
    if kind == "mlp":
        return MLPEncoder(in_shape, out_dim, **kwargs)  # type: ignore[arg-type]
    raise InvalidInputError(f"unknown encoder kind {kind!r}; use one of {ENCODER_KINDS}")
