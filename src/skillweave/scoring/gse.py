"""Goal Score Estimator G (thesis §3.3.1): encoder head(s) + MDN tail over progress g ∈ [0, 1].

Trained from a few full-task demonstrations that are not time-aligned: frame t of a demonstration of
length T is labelled t/(T−1) and the mixture's modes absorb the different speeds. Several feature keys
(camera views, or a latent/state vector) can be combined: each gets its own head and the features are
concatenated before the MDN.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from skillweave.core.episode import STATE, Episode, check_episodes
from skillweave.core.interfaces import ScoreDistribution
from skillweave.core.validation import InvalidInputError
from skillweave.networks import MDNHead, make_encoder, mdn_nll
from skillweave.networks.checkpoint import (
    NORMALIZATION_FILE,
    Checkpoint,
    Checkpointable,
    CheckpointData,
    load_state_strict,
)
from skillweave.networks.normalization import FeatureNormalizer
from skillweave.networks.training import TrainReport, train_with

Inputs = Mapping[str, np.ndarray] | np.ndarray


@dataclass
class GSEConfig:
    """Goal Score Estimator settings; defaults follow §3.4.2 (Adam, wd 1e-6, batch 120, 200 epochs, K=24).

    Args:
        feature_keys: episode features read by the estimator (one head each), e.g. camera image keys.
        image_encoder: head for image features: ``"small"`` | ``"resnet18"`` | ``"resnet50"``.
        feature_dim: output size of each head.
        vector_hidden: hidden widths of the MLP head used for vector features.
        n_mixtures: K Gaussian components of the MDN.
        val_fraction: share of frames held out to monitor the validation NLL (used when ``patience`` is set).
        patience: early-stopping patience in epochs (``None``: train all ``epochs``).
        min_scale: floor on component σ, so near-duplicate labels cannot drive the NLL to −∞.
        input_noise: std of Gaussian noise added to normalised *vector* inputs while training; with only
            a few demonstrations it smooths the estimator between them and keeps its intervals honest.
    """

    feature_keys: tuple[str, ...] = ("observation.images.head",)
    image_encoder: str = "small"
    feature_dim: int = 64
    vector_hidden: tuple[int, ...] = (128, 128)
    n_mixtures: int = 24
    epochs: int = 200
    batch_size: int = 120
    lr: float = 1e-3
    weight_decay: float = 1e-6
    val_fraction: float = 0.1
    patience: int | None = None
    min_scale: float = 0.02
    input_noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        self.feature_keys = tuple(self.feature_keys)
        self.vector_hidden = tuple(self.vector_hidden)
        if not self.feature_keys:
            raise InvalidInputError("GSEConfig.feature_keys must name at least one feature")

    @classmethod
    def for_vectors(cls, key: str = STATE, **overrides: Any) -> GSEConfig:
        """Settings for a planning-state *vector* feature (default key ``"observation.state"``, what
        :class:`~skillweave.core.GymStateEncoder` frames are stored under) instead of the image default.

        The vector defaults differ from the image ones only where a few demonstrations of a low-dimensional
        state need it: ``input_noise=0.05`` (normalised units) smooths the estimator between the
        demonstrations' states. Any field can be overridden, e.g. ``GSEConfig.for_vectors(epochs=100)``.
        """
        return cls(**{"feature_keys": (key,), "input_noise": 0.05, **overrides})


class _GSENet(nn.Module):
    def __init__(self, config: GSEConfig, norms: Sequence[FeatureNormalizer]) -> None:
        super().__init__()
        heads = []
        for n in norms:
            if n.is_image:
                heads.append(make_encoder(config.image_encoder, n.in_shape, config.feature_dim))
            else:
                heads.append(make_encoder("mlp", n.in_shape, config.feature_dim, hidden=config.vector_hidden))
        self.heads = nn.ModuleList(heads)
        # Image heads run channels-last: oneDNN's NHWC convolutions train the small head ~20 % faster on CPU
        # (docs/performance.md); the inputs are converted in forward, the weights here.
        self.is_image = [n.is_image for n in norms]
        for h, img in zip(self.heads, self.is_image):
            if img:
                h.to(memory_format=torch.channels_last)
        self.act = nn.LeakyReLU(0.2)
        self.mdn = MDNHead(
            config.feature_dim * len(norms), 1, config.n_mixtures, min_log_scale=float(np.log(config.min_scale))
        )

    def forward(self, xs: Sequence[torch.Tensor]):
        xs = [x.contiguous(memory_format=torch.channels_last) if img else x for x, img in zip(xs, self.is_image)]
        return self.mdn(self.act(torch.cat([h(x) for h, x in zip(self.heads, xs)], dim=1)))


@dataclass
class GoalScoreEstimator(Checkpointable, kind="GoalScoreEstimator"):
    """G(s): distribution over task progress of an observation; see module docstring.

    Use :meth:`fit` on demonstrations, then :meth:`score` (mixture mean, clipped to [0, 1]) or
    :meth:`distribution`. Inputs are a dict ``feature key -> array (N, *frame_shape)``, or a bare array
    when the estimator has a single feature key (then it also serves as a ``GoalScorer`` over vectors).
    """

    config: GSEConfig = field(default_factory=GSEConfig)
    norms: list[FeatureNormalizer] = field(default_factory=list)
    net: _GSENet | None = None
    report: TrainReport | None = None

    # -- training ---------------------------------------------------------------------------------------
    def fit(self, demonstrations: Sequence[Episode], progress: bool = False) -> TrainReport:
        """Train on full-task demonstrations (labels t/(T−1)); returns the training report."""
        cfg = self.config
        check_episodes(demonstrations, cfg.feature_keys)
        for i, ep in enumerate(demonstrations):
            if len(ep) < 2:
                raise InvalidInputError(
                    f"demonstration {i} has a single frame; progress labels t/(T-1) need at least 2 frames"
                )
        data = {k: np.concatenate([ep[k] for ep in demonstrations]) for k in cfg.feature_keys}
        labels = np.concatenate([ep.progress() for ep in demonstrations]).astype(np.float32)
        torch.manual_seed(cfg.seed)
        self.norms = [FeatureNormalizer.fit(data[k], k) for k in cfg.feature_keys]
        self.net = _GSENet(cfg, self.norms)
        xs = [n.transform(data[k]) for n, k in zip(self.norms, cfg.feature_keys)]
        y = torch.from_numpy(labels)[:, None]
        n = len(y)
        rng = np.random.default_rng(cfg.seed)
        perm = rng.permutation(n)
        n_val = round(cfg.val_fraction * n) if cfg.patience is not None else 0
        val, train = torch.from_numpy(perm[:n_val]), torch.from_numpy(perm[n_val:])
        net = self.net

        noisy = [cfg.input_noise > 0 and not n.is_image for n in self.norms]

        def loss(idx: torch.Tensor) -> torch.Tensor:
            rows = train[idx]
            batch = [x[rows] + cfg.input_noise * torch.randn_like(x[rows]) if z else x[rows] for x, z in zip(xs, noisy)]
            return mdn_nll(net(batch), y[rows]).mean()

        def val_loss() -> float:
            return float(mdn_nll(net([x[val] for x in xs]), y[val]).mean())

        self.report = train_with(cfg, [net], loss, len(train), val_loss if n_val else None, "GSE", progress)
        return self.report

    # -- inference --------------------------------------------------------------------------------------
    def _inputs(self, inputs: Inputs) -> list[np.ndarray]:
        if self.net is None:
            raise RuntimeError("the Goal Score Estimator is not trained; call fit() or load()")
        keys = self.config.feature_keys
        if not isinstance(inputs, Mapping):
            if len(keys) != 1:
                raise InvalidInputError(f"this estimator reads {len(keys)} features {keys}; pass a dict of arrays")
            inputs = {keys[0]: inputs}
        missing = [k for k in keys if k not in inputs]
        if missing:
            raise InvalidInputError(f"inputs lack feature(s) {missing}; got {sorted(inputs)}")
        arrays = [n.check(np.asarray(inputs[k]), k) for n, k in zip(self.norms, keys)]
        if len({len(a) for a in arrays}) != 1:
            raise InvalidInputError(f"features have different batch sizes: {[len(a) for a in arrays]}")
        return arrays

    @torch.no_grad()
    def distribution(self, inputs: Inputs, batch_size: int = 1024) -> ScoreDistribution:
        """Mixture over progress per input: weights, means, scales each (N, K)."""
        arrays = self._inputs(inputs)
        assert self.net is not None
        self.net.eval()
        w, m, s = [], [], []
        for i in range(0, len(arrays[0]), batch_size):
            p = self.net([n.transform(a[i : i + batch_size]) for n, a in zip(self.norms, arrays)])
            w.append(p.weights.numpy())
            m.append(p.means[..., 0].numpy())
            s.append(p.scales[..., 0].numpy())
        if not w:
            k = self.config.n_mixtures
            return ScoreDistribution(np.zeros((0, k)), np.zeros((0, k)), np.zeros((0, k)))
        return ScoreDistribution(
            np.concatenate(w).astype(np.float64),
            np.concatenate(m).astype(np.float64),
            np.concatenate(s).astype(np.float64),
        )

    def score(self, inputs: Inputs, batch_size: int = 1024) -> np.ndarray:
        """array, shape (N,): expected progress (mixture mean), clipped to [0, 1]."""
        return np.clip(self.distribution(inputs, batch_size).mean(), 0.0, 1.0)

    # -- persistence: Checkpointable ------------------------------------------------------------------
    checkpoint_normalization = True

    def checkpoint_data(self) -> CheckpointData:
        """Settings and input shapes, the network's weights, per-feature normalisation stats."""
        if self.net is None:
            raise RuntimeError("nothing to save: the estimator is not trained")
        return CheckpointData(
            {"config": dataclasses.asdict(self.config), "frame_shapes": [list(n.frame_shape) for n in self.norms]},
            self.net.state_dict(),
            [n.to_dict() for n in self.norms],
        )

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> GoalScoreEstimator:
        """One stats entry per feature key; a config that does not match the weights is an error."""
        d, stats = checkpoint.directory, checkpoint.normalization
        cfg = checkpoint.settings(GSEConfig)
        if not isinstance(stats, list):
            raise InvalidInputError(f"{d / NORMALIZATION_FILE} must hold a list of per-feature stats")
        norms = [FeatureNormalizer.from_dict(x, f"{d / NORMALIZATION_FILE} [{i}]") for i, x in enumerate(stats)]
        if len(norms) != len(cfg.feature_keys):
            raise InvalidInputError(
                f"{d}: {NORMALIZATION_FILE} has stats for {len(norms)} features, config names {len(cfg.feature_keys)}"
            )
        net = _GSENet(cfg, norms)
        load_state_strict(net, checkpoint.tensors, f"Goal Score Estimator checkpoint {d}")
        net.eval()
        return cls(cfg, norms, net)

    def describe(self) -> dict[str, Any]:
        """JSON-able summary (config, input shapes, training report)."""
        return {
            "config": dataclasses.asdict(self.config),
            "frame_shapes": [list(n.frame_shape) for n in self.norms],
            "report": dataclasses.asdict(self.report) if self.report else None,
        }
