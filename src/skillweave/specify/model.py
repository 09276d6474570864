"""Specification model (§4.4, Fig 24, Eq. 11): conv (β-)VAE over the scene + validity classifier C_s.

E(I) → z_I ∈ R^15 (conv 16-8-4, 3×3, stride 2, then a linear layer), a deconvolutional decoder D(z_I),
and a 3-layer MLP C(z_I, z_θ, s) → p(valid). By default (``path_points`` > 0) C also sees the
encoder's second conv maps pooled (max, mean) along the decoded path Bz⁻¹(z_θ): "this path passes
over that item" is then a local, translation-equivariant feature instead of something the MLP must
learn from z_I on a few dozen scenes (a deviation from Fig 24; docs/specify.md). The user type s
enters the classifier as a one-hot (or any convex blend of one-hots), so do(S := s) interventions and
interpolation between specifications are both inputs to the same network. Loss (Eq. 11): α·reconstruction + β·KL + BCE.

Variants (§4.7.2): ``full`` (α, β ≠ 0), ``ae`` (β = 0, deterministic encoder) and ``classifier``
(α = β = 0). Everything works on a user's own data: any 100×100 RGB scenes, point sequences from
``start`` to ``goal``, labels and type names.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from skillweave.core.validation import InvalidInputError, check_finite
from skillweave.networks.checkpoint import Checkpoint, Checkpointable, CheckpointData, load_state_strict
from skillweave.representation.losses import gaussian_kl, reparameterize
from skillweave.specify.bezier import bezier_path, fit_control_points

VARIANTS = ("full", "ae", "classifier")


@dataclass
class SpecificationConfig:
    """Architecture, loss weights and optimisation of one specification model."""

    user_types: tuple[str, ...] = ("careful", "normal", "aggressive")
    start: tuple[float, float] = (0.08, 0.08)
    goal: tuple[float, float] = (0.92, 0.92)
    variant: str = "full"
    image_size: int = 100
    latent_dim: int = 15
    channels: tuple[int, int, int] = (16, 8, 4)
    hidden: int = 128
    classifier_heads: str = "shared"  # "shared": one MLP C(z_I, z_θ, s); "per_type": one MLP C_s per user type
    encoder_head: str = "flatten"  # "flatten" (Fig 24) or "keypoints": soft-argmax of the 4 maps → linear
    keypoint_log_temp: float = 1.5  # initial log inverse temperature of the soft-argmax
    path_points: int = 48  # > 0: C also sees encoder maps pooled along Bz⁻¹(z_θ) at this many points
    path_offsets: tuple[float, ...] = ()  # also pool along the two parallel curves at each ± offset (table units)
    path_blur: int = 0  # > 0: box-blur the pooled maps (kernel 2·this + 1) so edits get gradients inside items
    path_layers: tuple[int, ...] = (2, 3)  # pooled conv ReLU maps (1: 16 ch at 50², 2: 8 at 25², 3: 4 at 13²)
    z_dropout: float = 0.0  # dropout on z_I at C's input in training (against memorising scenes); 1: C never sees z_I
    coord_channels: bool = False  # CoordConv: append normalised x / y channels to the encoder input
    edit_sigma: float = 0.4  # editing: initial σ of the Gaussian smoothing of log C_s (normalised z_θ), 0 = off
    edit_draws: int = 32  # editing: perturbations per start and step when edit_sigma > 0
    alpha: float = 5.0  # × mean squared pixel error
    beta: float = 1e-3  # × KL per scene (nats)
    lr: float = 3e-3
    weight_decay: float = 1e-2
    steps: int = 400
    scene_batch: int = 12
    recon_batch: int = 4  # images of each scene batch that are decoded (an unbiased, cheaper Eq. 11 term)
    sample_for_classifier: bool = False  # C sees a sample of q(z_I | I) (True) or its mean
    augment: bool = True  # start↔goal-preserving mirror symmetries of the table (needs symmetric start/goal)
    colour_augment: bool = True  # random RGB channel permutation per scene and step (item colour ≠ identity)
    hue_rotate: bool = False  # also rotate each scene's colours by a uniform random angle about the grey axis
    contrast_jitter: float = 0.0  # scale each scene's deviation from its median colour by U(1 − this, 1 + this)
    mirror_predict: bool = False  # predict_proba averages over the mirrors `augment` uses (needs the same start/goal)
    item_colour_jitter: float = 0.0  # > 0: each item (blob off the median colour) × its own RGB gains U(1 ± this)
    item_contrast: float = 1.0  # > 1: each item's deviation from its mean colour × log-U(1 / this, this)
    endpoint_tol: float = 0.02
    seed: int = 0
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise InvalidInputError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.variant == "ae":
            self.beta = 0.0
        if self.variant == "classifier":
            self.alpha = self.beta = 0.0
        self.user_types = tuple(self.user_types)
        self.start, self.goal = tuple(map(float, self.start)), tuple(map(float, self.goal))
        self.channels = tuple(self.channels)
        self.path_layers = tuple(self.path_layers)
        self.path_offsets = tuple(float(o) for o in self.path_offsets)
        if not all(np.isfinite(o) and o >= 0 for o in self.path_offsets):
            raise InvalidInputError(f"path_offsets must be distances >= 0 (table units), got {self.path_offsets}")


class RowMaps(NamedTuple):
    """Encoder maps of a batch of images (list over conv layers, None where unused) and the image of each row."""

    maps: list[torch.Tensor | None]
    index: torch.Tensor


class SpecificationNet(nn.Module):
    """Encoder q_φ(z_I | I), decoder p_ψ(I | z_I) and classifier C(z_I, z_θ, s)."""

    def __init__(self, cfg: SpecificationConfig) -> None:
        super().__init__()
        c1, c2, c3 = cfg.channels
        self.side = (cfg.image_size + 7) // 8
        flat = c3 * self.side**2
        self.head = cfg.encoder_head
        if self.head not in ("keypoints", "flatten"):
            raise InvalidInputError(f"encoder_head must be 'keypoints' or 'flatten', got {self.head!r}")
        self.coord = cfg.coord_channels
        self.conv = nn.Sequential(
            nn.Conv2d(5 if self.coord else 3, c1, 3, 2, 1), nn.ReLU(), nn.Conv2d(c1, c2, 3, 2, 1), nn.ReLU(),
            nn.Conv2d(c2, c3, 3, 1 if self.head == "keypoints" else 2, 1),
        )
        self.path_points = cfg.path_points
        self.z_dropout = cfg.z_dropout
        self.path_blur = cfg.path_blur
        st, gl = np.array(cfg.start), np.array(cfg.goal)
        self.register_buffer("start", torch.as_tensor(st, dtype=torch.float32), persistent=False)
        self.register_buffer("goal", torch.as_tensor(gl, dtype=torch.float32), persistent=False)
        self.z_centre = torch.as_tensor((st + gl) / 2, dtype=torch.float32)
        self.z_scale = float(np.linalg.norm(gl - st))
        n_feat = 3 * c3 if self.head == "keypoints" else flat
        self.fc = nn.Linear(n_feat, 2 * cfg.latent_dim)
        self.log_temp = nn.Parameter(torch.full((), float(cfg.keypoint_log_temp)))
        self.decoder_fc = nn.Sequential(nn.Linear(cfg.latent_dim, flat), nn.ReLU())
        self.decoder = nn.Sequential(
            nn.ConvTranspose2d(c3, c2, 3, 2, 1), nn.ReLU(),
            nn.ConvTranspose2d(c2, c1, 3, 2, 1, output_padding=1), nn.ReLU(),
            nn.ConvTranspose2d(c1, 3, 3, 2, 1, output_padding=1), nn.Sigmoid(),
        )
        if not cfg.path_layers or not set(cfg.path_layers) <= {1, 2, 3}:
            raise InvalidInputError(f"path_layers must be a non-empty subset of (1, 2, 3), got {cfg.path_layers}")
        self.path_layers = tuple(cfg.path_layers)
        self.path_offsets = tuple(cfg.path_offsets)
        n_path = 2 * (1 + len(self.path_offsets)) * sum((c1, c2, c3)[layer - 1] for layer in self.path_layers)
        if cfg.classifier_heads not in ("shared", "per_type"):
            raise InvalidInputError(f"classifier_heads must be 'shared' or 'per_type', got {cfg.classifier_heads!r}")
        self.per_type = cfg.classifier_heads == "per_type"
        n_in = cfg.latent_dim + 2 + (0 if self.per_type else len(cfg.user_types)) + (n_path if self.path_points else 0)

        def mlp() -> nn.Sequential:
            return nn.Sequential(nn.Linear(n_in, cfg.hidden), nn.ReLU(), nn.Linear(cfg.hidden, cfg.hidden), nn.ReLU(),
                                 nn.Linear(cfg.hidden, 1))

        # per_type: C_s of type s alone; a blend of types blends their logits
        self.classifier = nn.ModuleList([mlp() for _ in cfg.user_types]) if self.per_type else mlp()
        self.c3 = c3
        # NHWC: the oneDNN kernels for these few-channel convs run ~1.5× faster in that layout on CPU
        self.to(memory_format=torch.channels_last)

    def encode(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """images (B, 3, H, W) in [0, 1] → (mu, logvar), each (B, latent_dim)."""
        mu, logvar, _ = self.encode_maps(images)
        return mu, logvar

    def encode_maps(self, images: torch.Tensor, median: torch.Tensor | None = None
                    ) -> tuple[torch.Tensor, torch.Tensor, list[torch.Tensor]]:
        """images (B, 3, H, W) → (mu, logvar) (B, latent_dim) and the ReLU maps of conv 1, 2 and 3.

        ``median``: the images' per-channel median colours (B, 3) if already known (computed otherwise).
        """
        if median is None:
            median = images.flatten(2).median(-1).values
        # items stand out against the per-image background (median colour), whatever the table shade
        centred = (images - median[..., None, None]) * 4.0
        if self.coord:
            b, _, h, w = centred.shape
            ys = torch.linspace(1, -1, h)[:, None].expand(h, w)
            xs = torch.linspace(-1, 1, w)[None, :].expand(h, w)
            centred = torch.cat([centred, torch.stack([xs, ys]).expand(b, 2, h, w)], dim=1)
        first = self.conv[:2](centred.contiguous(memory_format=torch.channels_last))
        mid = self.conv[2:4](first)
        maps = self.conv[4](mid)
        if self.head == "flatten":
            feat = nn.functional.relu(maps).flatten(1)
        else:  # where each map fires (soft-argmax, table-like coordinates in [-1, 1]) and how strongly
            h, w = maps.shape[-2:]
            flat = maps.flatten(2) * self.log_temp.exp()
            att = flat.softmax(-1)
            ys = torch.linspace(1, -1, h).repeat_interleave(w)
            xs = torch.linspace(-1, 1, w).repeat(h)
            feat = torch.cat([(att * xs).sum(-1), (att * ys).sum(-1), flat.logsumexp(-1) / 10.0], dim=-1)
        mu, logvar = self.fc(feat).chunk(2, dim=-1)
        return mu, logvar.clamp(-8, 4), [first, mid, nn.functional.relu(maps)]

    def path_pool(self, maps: RowMaps, z_theta: torch.Tensor) -> torch.Tensor:
        """Max and mean of the ``path_layers`` maps along the Bézier path of each z_theta (N, 2), and along the
        two parallel curves at each of ± ``path_offsets`` (pooled together) → (N, 2 (1 + n_offsets) Σ C_l)."""
        z = z_theta * self.z_scale + self.z_centre
        t = torch.linspace(0, 1, self.path_points)[None, :, None]
        pts = (1 - t) ** 2 * self.start + 2 * t * (1 - t) * z[:, None, :] + t**2 * self.goal  # (N, P, 2)
        curves = [pts]
        if self.path_offsets:  # unit normals of the curve from its derivative
            d = 2 * (1 - t) * (z[:, None, :] - self.start) + 2 * t * (self.goal - z[:, None, :])
            nrm = torch.stack([-d[..., 1], d[..., 0]], -1) / d.norm(dim=-1, keepdim=True).clamp(min=1e-6)
            curves += [torch.cat([pts + o * nrm, pts - o * nrm], dim=1) for o in self.path_offsets]
        n_pts = [c.shape[1] for c in curves]
        allp = torch.cat(curves, dim=1)
        grid = torch.stack([2 * allp[..., 0] - 1, 1 - 2 * allp[..., 1]], dim=-1)[:, None]  # row 0 = top
        out = []
        for layer in self.path_layers:
            mp = maps.maps[layer - 1]
            if self.path_blur:
                k = 2 * self.path_blur + 1
                mp = nn.functional.avg_pool2d(mp, k, 1, self.path_blur, count_include_pad=False)
            vals = nn.functional.grid_sample(mp[maps.index], grid, align_corners=False).squeeze(2)  # (N, C, ΣP)
            for v in vals.split(n_pts, dim=-1):
                out += [v.amax(-1), v.mean(-1)]
        return torch.cat(out, dim=-1)

    def decode(self, z_img: torch.Tensor) -> torch.Tensor:
        h = self.decoder_fc(z_img).view(-1, self.c3, self.side, self.side)
        return self.decoder(h.contiguous(memory_format=torch.channels_last))

    def rows_of(self, maps: list[torch.Tensor], index: torch.Tensor) -> RowMaps | None:
        """The pooled layers' maps (each (B, C_l, h_l, w_l); None where unused) and each row's image index
        (N,), for ``logit``; None when pooling is off."""
        if not self.path_points:
            return None
        return RowMaps([m if i + 1 in self.path_layers else None for i, m in enumerate(maps)],
                       torch.as_tensor(index, dtype=torch.long))

    def logit(self, z_img: torch.Tensor, z_theta: torch.Tensor, s: torch.Tensor,
              maps: RowMaps | None = None) -> torch.Tensor:
        """Validity logit; z_img (N, K), z_theta (N, 2) normalised, s (N, n_types) → (N,).

        ``maps``: the conv ReLU maps and each row's image (``rows_of``), needed when ``path_points`` > 0.
        """
        if self.z_dropout >= 1:  # C never sees z_I (its input stays, as zeros, so the layout is unchanged)
            z_img = torch.zeros_like(z_img)
        parts = [nn.functional.dropout(z_img, self.z_dropout, self.training), z_theta]
        if not self.per_type:
            parts.append(s)
        if self.path_points:
            if maps is None:
                raise InvalidInputError("this model pools encoder maps along the path: pass maps")
            parts.append(self.path_pool(maps, z_theta))
        x = torch.cat(parts, dim=-1)
        if not self.per_type:
            return self.classifier(x).squeeze(-1)
        out = torch.zeros(len(x))
        for j, head in enumerate(self.classifier):  # each head runs only on the rows that weight it
            rows = torch.nonzero(s[:, j]).squeeze(-1)
            if len(rows):
                out = out.index_add(0, rows, s[rows, j] * head(x[rows]).squeeze(-1))
        return out


def colour_jitter(x: torch.Tensor, gen: torch.Generator, hue: bool, contrast: float) -> torch.Tensor:
    """Per image of x (B, 3, H, W) in [0, 1]: rotate colours by a uniform angle about the grey axis (``hue``)
    and scale the deviation from the median colour by U(1 − ``contrast``, 1 + ``contrast``); clipped to [0, 1]."""
    b = len(x)
    if hue:
        th = (torch.rand(b, generator=gen) * 2 - 1) * torch.pi
        u = torch.full((3,), 3**-0.5)
        ux = torch.tensor([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
        rot = (th.cos()[:, None, None] * torch.eye(3) + th.sin()[:, None, None] * ux
               + (1 - th.cos())[:, None, None] * torch.outer(u, u))
        x = torch.einsum("bij,bjhw->bihw", rot, x)
    if contrast:
        med = x.flatten(2).median(-1).values[..., None, None]
        c = 1 + (torch.rand(b, 1, 1, 1, generator=gen) * 2 - 1) * contrast
        x = med + (x - med) * c
    return x.clamp(0, 1)


def item_labels(images: torch.Tensor, medians: torch.Tensor, threshold: float = 0.08) -> torch.Tensor:
    """Connected blobs that differ from the image's median colour by > ``threshold`` (any channel).

    images (B, 3, H, W) in [0, 1], medians (B, 3) → int64 labels (B, H, W), 0 = background, 1… = blobs.
    """
    from scipy import ndimage

    off = ((images - medians[..., None, None]).abs().amax(1) > threshold).numpy()
    return torch.as_tensor(np.stack([ndimage.label(m)[0] for m in off]), dtype=torch.long)


def item_colour_jitter(x: torch.Tensor, labels: torch.Tensor, amount: float, gen: torch.Generator,
                       contrast: float = 1.0) -> torch.Tensor:
    """Recolour every labelled blob of x (B, 3, H, W): its own RGB gains U(1 − amount, 1 + amount) and, if
    ``contrast`` > 1, its pixels' deviation from the blob's mean colour scaled by a log-uniform factor in
    [1 / contrast, contrast].

    Why: the novel test items have new colours and a new rim / body contrast; a per-scene channel permutation
    keeps the training set's colour ↔ type pairing inside each scene; with per-item colours the type must come
    from shape and size.
    """
    b, n = len(x), int(labels.max()) + 1
    gains = 1 + (torch.rand(b, n, 3, generator=gen) * 2 - 1) * amount
    gains[:, 0] = 1.0  # the table keeps its colour (and so its median)
    if contrast <= 1:  # only the item pixels change (a few per cent of the image): index just those
        bi, hi, wi = torch.nonzero(labels, as_tuple=True)
        out = x.clone()
        out[bi, :, hi, wi] = (x[bi, :, hi, wi] * gains[bi, labels[bi, hi, wi]]).clamp(0, 1)
        return out
    rows = torch.arange(b)[:, None, None]
    out = x * gains[rows, labels].permute(0, 3, 1, 2)
    flat = (labels + rows * n).flatten()  # blob id per pixel, (B·H·W,)
    count = torch.bincount(flat, minlength=b * n).clamp(min=1)
    pix = out.permute(0, 2, 3, 1).reshape(-1, 3)
    mean = torch.stack([torch.bincount(flat, pix[:, c], b * n) for c in range(3)], -1) / count[:, None]
    scale = torch.exp((torch.rand(b * n, generator=gen) * 2 - 1) * float(np.log(contrast)))
    scale.view(b, n)[:, 0] = 1.0
    m = mean[flat]
    pix = m + (pix - m) * scale[flat, None]
    return pix.reshape(b, *labels.shape[1:], 3).permute(0, 3, 1, 2).clamp(0, 1)


def mirror_views(images: torch.Tensor, z: torch.Tensor | np.ndarray) -> list[tuple[torch.Tensor, Any]]:
    """The scene and its mirrors that keep {start, goal} on opposite corners: identity, across y = x,
    across y = 1 − x and the half turn. images (B, 3, H, W), control points z (n, 2) (tensor or array)."""
    swap = z[..., [1, 0]]  # (x, y) → (y, x)
    return [(images, z),
            (images.transpose(2, 3).flip(2, 3), swap),  # (x, y) → (y, x)
            (images.transpose(2, 3), 1 - swap),  # (x, y) → (1 − y, 1 − x)
            (images.flip(2, 3), 1 - z)]  # (x, y) → (1 − x, 1 − y)


def images_to_tensor(images: np.ndarray, size: int) -> torch.Tensor:
    """uint8/float images, shape (n, size, size, 3) → float tensor (n, 3, size, size) in [0, 1]."""
    arr = np.asarray(images)
    if arr.ndim == 3:
        arr = arr[None]
    if arr.ndim != 4 or arr.shape[1:] != (size, size, 3):
        raise InvalidInputError(
            f"scene images must be RGB arrays of shape (n, {size}, {size}, 3) (or one ({size}, {size}, 3)); "
            f"got {arr.shape}. Resize them to {size}×{size} first"
        )
    arr = arr.astype(np.float32)
    if arr.max() > 1.0 + 1e-6:
        arr = arr / 255.0
    return torch.from_numpy(np.ascontiguousarray(arr.transpose(0, 3, 1, 2)))


@dataclass
class SpecificationData:
    """Demonstrations for fitting: scenes, per-trajectory scene index, control points, labels, types.

    Attributes:
        images: array, shape (n_scenes, H, W, 3).
        scene: int array, shape (n,), which image each trajectory was shown in.
        z: array, shape (n, 2), Bézier control points (``from_trajectories`` fits them).
        valid: bool array, shape (n,).
        user_type: list of n type names.
    """

    images: np.ndarray
    scene: np.ndarray
    z: np.ndarray
    valid: np.ndarray
    user_type: list[str]

    @classmethod
    def from_trajectories(cls, images: np.ndarray, scene: Sequence[int], trajectories: Sequence[np.ndarray],
                          valid: Sequence[bool], user_type: Sequence[str], cfg: SpecificationConfig
                          ) -> SpecificationData:
        """Fit z_θ to each point sequence (checked against the config's start/goal) and validate."""
        n = len(trajectories)
        if not (len(scene) == len(valid) == len(user_type) == n):
            raise InvalidInputError(
                f"scene ({len(scene)}), trajectories ({n}), valid ({len(valid)}) and user_type "
                f"({len(user_type)}) must have one entry per trajectory"
            )
        z = fit_control_points(trajectories, np.array(cfg.start), np.array(cfg.goal), cfg.endpoint_tol)
        return cls(np.asarray(images), np.asarray(scene, int), z, np.asarray(valid, bool), list(user_type))

    def extend(self, scene: Sequence[int], z: np.ndarray, valid: Sequence[bool],
               user_type: Sequence[str]) -> SpecificationData:
        """A copy with more labelled examples on the same images (e.g. answered queries); z shape (m, 2)."""
        z = check_finite(np.asarray(z, float).reshape(-1, 2), "control points z")
        scene = np.asarray(scene, int).reshape(-1)
        if not (len(scene) == len(z) == len(valid) == len(user_type)):
            raise InvalidInputError(
                f"scene ({len(scene)}), z ({len(z)}), valid ({len(valid)}) and user_type ({len(user_type)}) "
                "must have one entry per example"
            )
        if len(scene) and (scene.min() < 0 or scene.max() >= len(self.images)):
            raise InvalidInputError(f"scene indices must lie in [0, {len(self.images)})")
        return SpecificationData(self.images, np.concatenate([self.scene, scene]), np.concatenate([self.z, z]),
                                 np.concatenate([self.valid, np.asarray(valid, bool)]),
                                 [*self.user_type, *user_type])


class SpecificationModel(Checkpointable, kind="SpecificationModel"):
    """Fit / predict / sample / edit / save / load around :class:`SpecificationNet`."""

    def __init__(self, cfg: SpecificationConfig) -> None:
        self.cfg = cfg
        torch.manual_seed(cfg.seed)
        self.net = SpecificationNet(cfg)
        self.z_low = np.minimum(cfg.start, cfg.goal).astype(float)
        self.z_high = np.maximum(cfg.start, cfg.goal).astype(float)
        self.history: list[dict[str, float]] = []

    # --- conditioning helpers -------------------------------------------------------------------
    def type_vector(self, user_type: str | Sequence[float] | dict[str, float]) -> np.ndarray:
        """One-hot for a type name, or a blend: weights over ``cfg.user_types`` (dict or sequence)."""
        types = self.cfg.user_types
        if isinstance(user_type, str):
            if user_type not in types:
                raise InvalidInputError(f"unknown user type {user_type!r}; this model knows {', '.join(types)}")
            v = np.zeros(len(types))
            v[types.index(user_type)] = 1.0
            return v
        if isinstance(user_type, dict):
            bad = set(user_type) - set(types)
            if bad:
                raise InvalidInputError(f"unknown user type(s) {sorted(bad)}; this model knows {', '.join(types)}")
            return np.array([float(user_type.get(t, 0.0)) for t in types])
        v = check_finite(user_type, "user-type weights")
        if v.shape != (len(types),):
            raise InvalidInputError(f"user-type weights need shape ({len(types)},), got {v.shape}")
        return v

    def _norm_z(self, z: np.ndarray | torch.Tensor) -> torch.Tensor:
        c = (np.array(self.cfg.start) + np.array(self.cfg.goal)) / 2
        scale = float(np.linalg.norm(np.array(self.cfg.goal) - np.array(self.cfg.start)))
        z = torch.as_tensor(z, dtype=torch.float32)
        return (z - torch.as_tensor(c, dtype=torch.float32)) / scale

    def _check_data(self, data: SpecificationData) -> None:
        n = len(data.z)
        if n == 0:
            raise InvalidInputError("no demonstrations to fit")
        check_finite(data.z, "control points z")
        if data.z.shape != (n, 2) or data.valid.shape != (n,) or data.scene.shape != (n,) or len(data.user_type) != n:
            raise InvalidInputError("z (n, 2), valid (n,), scene (n,) and user_type (n) must agree in n")
        if data.scene.min() < 0 or data.scene.max() >= len(data.images):
            raise InvalidInputError(f"scene indices must lie in [0, {len(data.images)}), got "
                                    f"[{data.scene.min()}, {data.scene.max()}]")
        for t in set(data.user_type):
            self.type_vector(t)

    # --- training -----------------------------------------------------------------------------------
    def fit(self, data: SpecificationData, steps: int | None = None) -> SpecificationModel:
        """Minimise Eq. 11 on ``data``; returns self. Full-batch over trajectories of a scene mini-batch."""
        self._check_data(data)
        cfg = self.cfg
        imgs = images_to_tensor(data.images, cfg.image_size)
        z = torch.as_tensor(data.z, dtype=torch.float32)
        scene = torch.as_tensor(data.scene)
        s = torch.as_tensor(np.stack([self.type_vector(t) for t in data.user_type]), dtype=torch.float32)
        v = torch.as_tensor(data.valid, dtype=torch.float32)
        if cfg.augment:
            imgs, z, scene, s, v = self._augment(imgs, z, scene, s, v)
        zn = self._norm_z(z)
        lo, hi = data.z.min(0), data.z.max(0)
        pad = 0.1 * (hi - lo + 1e-6)
        self.z_low, self.z_high = lo - pad, hi + pad
        gen = torch.Generator().manual_seed(cfg.seed)
        opt = torch.optim.AdamW(self.net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        n_steps = steps or cfg.steps
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, n_steps, eta_min=cfg.lr * 0.05)
        n_img = len(imgs)
        medians = imgs.flatten(2).median(-1).values  # once: the encoder's centring colours (half the cost per step)
        items = item_labels(imgs, medians) if cfg.item_colour_jitter > 0 else None
        # per-scene index lists so a scene mini-batch selects its trajectories
        order = torch.argsort(scene)
        counts = torch.bincount(scene, minlength=n_img)
        offsets = torch.cumsum(counts, 0) - counts
        pos_w = (1 - v).sum().clamp(min=1) / v.sum().clamp(min=1)
        self.net.train()
        for _ in range(n_steps):
            batch = torch.randperm(n_img, generator=gen)[: cfg.scene_batch]
            local = torch.full((n_img,), -1, dtype=torch.long)
            local[batch] = torch.arange(len(batch))
            rows = torch.cat([order[offsets[b]: offsets[b] + counts[b]] for b in batch.tolist()])
            x, med = imgs[batch], medians[batch]
            if items is not None:
                x = item_colour_jitter(x, items[batch], cfg.item_colour_jitter, gen, cfg.item_contrast)
            if cfg.colour_augment:  # a channel permutation permutes the per-channel medians
                perm = torch.argsort(torch.rand(len(batch), 3, generator=gen), dim=1)
                x = x[torch.arange(len(batch))[:, None], perm]
                med = med[torch.arange(len(batch))[:, None], perm]
            if cfg.hue_rotate or cfg.contrast_jitter:
                x = colour_jitter(x, gen, cfg.hue_rotate, cfg.contrast_jitter)
                med = None
            mu, logvar, maps = self.net.encode_maps(x, med)
            loss = torch.zeros(())
            rec = kl = torch.zeros(())
            if cfg.alpha > 0:
                r = slice(0, cfg.recon_batch)
                z_rec = mu[r]
                if cfg.beta > 0:
                    z_rec = reparameterize(z_rec, logvar[r], gen)
                rec = ((self.net.decode(z_rec) - x[r]) ** 2).mean()
                loss = loss + cfg.alpha * rec
            if cfg.beta > 0:
                kl = gaussian_kl(mu, logvar).sum(-1).mean()
                loss = loss + cfg.beta * kl
            if len(rows):
                # C sees the posterior mean: the sampled z_I drowned the validity signal in our tests
                zc = mu
                if cfg.sample_for_classifier and cfg.beta > 0:
                    zc = mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()
                li = local[scene[rows]]
                logits = self.net.logit(zc[li], zn[rows], s[rows], self.net.rows_of(maps, li))
                w = torch.where(v[rows] > 0.5, pos_w, torch.ones(()))
                bce = nn.functional.binary_cross_entropy_with_logits(logits, v[rows], weight=w)
                loss = loss + bce
            else:
                bce = torch.zeros(())
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
        self.history.append({"rec": float(rec.detach()), "kl": float(kl.detach()), "bce": float(bce.detach())})
        self.net.eval()
        return self

    def _check_mirrors(self, option: str) -> None:
        st, gl = np.array(self.cfg.start), np.array(self.cfg.goal)
        if not (np.allclose(st[0], st[1]) and np.allclose(gl[0], gl[1]) and np.allclose(st + gl, 1.0)):
            raise InvalidInputError(
                f"{option}=True needs start and goal on opposite corners of the unit table "
                f"(start=(a, a), goal=(1-a, 1-a)); got start={st.tolist()}, goal={gl.tolist()}. Set {option}=False"
            )

    def _augment(self, imgs: torch.Tensor, z: torch.Tensor, scene: torch.Tensor, s: torch.Tensor,
                 v: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Add the mirror images of every scene that keep {start, goal}: across y = x and y = 1 − x."""
        self._check_mirrors("augment")
        n = len(imgs)
        views = mirror_views(imgs, z)
        return (torch.cat([x for x, _ in views]), torch.cat([zv for _, zv in views]),
                torch.cat([scene + i * n for i in range(4)]), s.repeat(4, 1), v.repeat(4))

    # --- inference ------------------------------------------------------------------------------------
    @torch.no_grad()
    def encode(self, images: np.ndarray) -> np.ndarray:
        """z_I (posterior mean) of images, shape (n, H, W, 3) → (n, latent_dim)."""
        return self.net.encode(images_to_tensor(images, self.cfg.image_size))[0].numpy()

    @torch.no_grad()
    def predict_proba(self, images: np.ndarray, z: np.ndarray, user_type: str | Sequence[float] | dict,
                      scene: np.ndarray | None = None) -> np.ndarray:
        """p(valid | I, z_θ, s).

        Args:
            images: array, shape (n_scenes, H, W, 3) (or one image).
            z: array, shape (n, 2), control points (fit them from point sequences with ``bezier``).
            user_type: a type name or blend weights.
            scene: int array, shape (n,), image of each z (default: 0 for one image, else arange).

        Returns:
            array, shape (n,).
        """
        x = images_to_tensor(images, self.cfg.image_size)
        z = check_finite(np.atleast_2d(z), "control points z")
        if scene is None:
            scene = np.zeros(len(z), int) if len(x) == 1 else np.arange(len(z))
        scene = np.asarray(scene, int)
        if len(scene) != len(z) or scene.max() >= len(x):
            raise InvalidInputError("scene must give one valid image index per control point")
        s = torch.as_tensor(self.type_vector(user_type), dtype=torch.float32).expand(len(z), -1)
        med = x.flatten(2).median(-1).values  # once: a mirror permutes pixels, so keeps every image's median
        if not self.cfg.mirror_predict:
            return self._proba(x, z, s, scene, med)
        self._check_mirrors("mirror_predict")
        # the mean over the table's start/goal-preserving mirrors, the symmetries `augment` trains on
        return np.mean([self._proba(xv, zv, s, scene, med) for xv, zv in mirror_views(x, z)], axis=0)

    def _proba(self, x: torch.Tensor, z: np.ndarray, s: torch.Tensor, scene: np.ndarray,
               median: torch.Tensor | None = None) -> np.ndarray:
        """C_s for images x (B, 3, H, W), control points z (n, 2), types s (n, n_types), scene (n,) → (n,);
        ``median``: the images' per-channel median colours (B, 3), if known."""
        zi, _, maps = self.net.encode_maps(x, median)
        zn, out = self._norm_z(z), []
        for i in range(0, len(z), 256):  # chunks bound the per-row copies of the maps that path_pool samples
            r = slice(i, i + 256)
            m = self.net.rows_of(maps, torch.as_tensor(scene[r]))
            out.append(torch.sigmoid(self.net.logit(zi[scene[r]], zn[r], s[r], m)))
        return torch.cat(out).numpy()

    def predict_trajectories(self, image: np.ndarray, trajectories: Sequence[np.ndarray],
                             user_type: str) -> np.ndarray:
        """Validity probabilities of point sequences in one scene; array, shape (n,)."""
        z = fit_control_points(trajectories, np.array(self.cfg.start), np.array(self.cfg.goal), self.cfg.endpoint_tol)
        return self.predict_proba(image, z, user_type)

    def sample_valid(self, image: np.ndarray, user_type: str | Sequence[float] | dict, n: int,
                     rng: np.random.Generator, n_proposals: int = 4000, threshold: float = 0.5
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Sample p(z_θ | valid, I, s) ∝ C_s(z_I, z_θ) · U(z_θ) by rejection; cluster into bundles.

        Returns:
            (z, bundle): array, shape (m ≤ n, 2), accepted control points, and int array, shape (m,),
            the bundle (cluster of valid solutions, DBSCAN) of each; -1 for isolated samples.
        """
        from sklearn.cluster import DBSCAN

        prop = rng.uniform(self.z_low, self.z_high, size=(n_proposals, 2))
        p = self.predict_proba(image, prop, user_type)
        keep = (rng.uniform(size=len(p)) < p) & (p > threshold)
        z = prop[keep][:n]
        if len(z) == 0:
            return z, np.zeros(0, int)
        eps = 0.06 * float(np.linalg.norm(self.z_high - self.z_low))
        labels = DBSCAN(eps=eps, min_samples=max(3, len(z) // 50)).fit_predict(z)
        return z, labels

    def edit(self, image: np.ndarray, z0: np.ndarray, user_type: str | Sequence[float] | dict,
             steps: int = 30, lr: float = 0.05, sigma: float | None = None, draws: int | None = None,
             seed: int = 0, clip: bool = True) -> np.ndarray:
        """Move control points towards validity under ``user_type`` by gradient ascent on log C_s.

        With ``sigma`` > 0 each step ascends the Gaussian-smoothed objective mean_j log C_s(z_θ + σ_k ε_j)
        over ``draws`` fixed draws ε_j (seeded by ``seed``), σ_k falling linearly from ``sigma`` at the
        first step to 0 after the last (normalised z_θ units): the path-pooled features are flat inside
        uniformly coloured items, and the perturbed points reach the item borders where the gradient is.

        Args:
            image: array, shape (H, W, 3), the scene.
            z0: array, shape (n, 2), initial control points.
            sigma, draws: smoothing; default ``cfg.edit_sigma`` / ``cfg.edit_draws`` (sigma 0: plain log C_s).
            clip: after every step, project z_θ onto the box of the training control points (``z_low``,
                ``z_high``), so edited paths stay within the demonstrated range.

        Returns:
            array, shape (steps + 1, n, 2): the path of every control point (first row = z0).
        """
        sigma = self.cfg.edit_sigma if sigma is None else float(sigma)
        draws = self.cfg.edit_draws if draws is None else int(draws)
        if sigma < 0 or draws < 1:
            raise InvalidInputError(f"edit needs sigma >= 0 and draws >= 1, got sigma={sigma}, draws={draws}")
        zi, _, maps = self.net.encode_maps(images_to_tensor(image, self.cfg.image_size))
        zi = zi.detach()
        z0 = check_finite(np.atleast_2d(z0), "initial control points")
        m = self.net.rows_of([mp.detach() for mp in maps], torch.zeros(len(z0), dtype=torch.long))
        zn = self._norm_z(z0).clone().requires_grad_(True)
        s = torch.as_tensor(self.type_vector(user_type), dtype=torch.float32).expand(len(z0), -1)
        opt = torch.optim.Adam([zn], lr=lr)
        scale = float(np.linalg.norm(np.array(self.cfg.goal) - np.array(self.cfg.start)))
        c = (np.array(self.cfg.start) + np.array(self.cfg.goal)) / 2
        box = self._norm_z(np.stack([self.z_low, self.z_high]))
        path = [z0.copy()]
        n, k = len(z0), draws if sigma > 0 else 1
        eps = torch.randn((k, n, 2), generator=torch.Generator().manual_seed(seed)) if sigma > 0 else None
        if k > 1:  # every draw of a start sees that start's maps
            s = s.repeat(k, 1)
            m = None if m is None else RowMaps(m.maps, m.index.repeat(k))
        for step in range(steps):
            zk = zn[None].expand(k, n, 2)
            if eps is not None:
                zk = zk + sigma * (1 - step / steps) * eps
            logit = self.net.logit(zi.expand(k * n, -1), zk.reshape(k * n, 2), s, m)
            loss = -nn.functional.logsigmoid(logit).sum() / k
            opt.zero_grad()
            loss.backward()
            opt.step()
            if clip:
                with torch.no_grad():
                    zn.copy_(torch.maximum(torch.minimum(zn, box[1]), box[0]))
            path.append(zn.detach().numpy() * scale + c)
        return np.stack(path)

    def path(self, z: np.ndarray, n_points: int = 50) -> np.ndarray:
        """Bz⁻¹: executable point sequence(s) of control point(s) z."""
        return bezier_path(z, np.array(self.cfg.start), np.array(self.cfg.goal), n_points)

    # --- persistence: Checkpointable -----------------------------------------------------------------
    checkpoint_untyped_ok = True  # checkpoints from before kinds: config.json without one

    def checkpoint_data(self) -> CheckpointData:
        """The settings (flat, with the z_θ box) and the network's weights."""
        doc = asdict(self.cfg)
        doc["z_box"] = [self.z_low.tolist(), self.z_high.tolist()]
        return CheckpointData(doc, self.net.state_dict())

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> SpecificationModel:
        """Settings of older checkpoints get the defaults they were trained with; every tensor's shape is
        checked against the settings."""
        doc = dict(checkpoint.config)
        box = doc.pop("z_box", None)
        doc.setdefault("path_points", 0)  # checkpoints from before path pooling have the Fig 24 classifier
        doc.setdefault("path_layers", [2])  # ... and before conv-3 pooling / z_I dropout became defaults
        doc.setdefault("z_dropout", 0.0)
        model = cls(Checkpoint(checkpoint.directory, checkpoint.kind, doc, {}).settings(SpecificationConfig, None))
        load_state_strict(model.net, checkpoint.tensors, str(checkpoint.directory))
        model.net.eval()
        if box is not None:
            model.z_low, model.z_high = np.array(box[0]), np.array(box[1])
        return model
