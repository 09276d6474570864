"""LfII in a learned space (§5.4, learned space): state maps from a camera image through a VAE latent, and
a GP dynamics model on that latent.

:class:`LatentStateMaps` gives Algorithm 1 its :class:`~skillweave.interact.lfii.StateMaps`: nodes live in
the latent (the encoder's posterior means), the policy reads the latent scaled by a data-driven length
(plus an optional discrete context such as the number of parts already inspected, a δ-kernel column of
the GP). After the first ``n_initial`` demonstrations the encoder is fitted on their frames; after each
further one it is fine-tuned, the scale is recomputed and — through ``StateMaps.refit`` — the loop rebuilds
the nodes and refits π in the new latent. :class:`LatentDynamics` (z_t, a_t) → z_{t+1} is refitted there too.

Why a scale: the RBF kernel's lengthscale is fixed (GPPolicyConfig), but a latent's spread changes with
every fine-tune; dividing by the median distance between training latents keeps "lengthscale ℓ" meaning
"ℓ × the typical distance between frames".
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from skillweave.core.validation import InvalidInputError
from skillweave.interact.lfii import Demonstration, Observations, StateMaps
from skillweave.interact.policy import GPPolicy, GPPolicyConfig


class ImageEncoder(Protocol):
    """What the maps need from a representation (``representation.ImageVAE`` implements it)."""

    def fit(self, images: np.ndarray, epochs: int | None = None, seed: int | None = None) -> Any: ...

    def fine_tune(self, images: np.ndarray, epochs: int, seed: int | None = None) -> Any: ...

    def encode(self, images: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class LatentMapsConfig:
    """Args:
    image_key: observation key of the camera image (T, H, W, 3) uint8.
    proprio_key: observation key of proprioception appended to the policy input (None: the latent alone),
        divided by ``proprio_scale`` (so the kernel's lengthscale ℓ spans ℓ·proprio_scale of it).
    context_key: observation key appended to the policy input as a discrete context (None: none).
    initial_epochs: epochs of the first fit (thesis 100).
    finetune_epochs: epochs of each fine-tune.
    finetune_frames: frames per fine-tune: the newest demonstration's, plus earlier ones drawn uniformly
        up to this many in all (None: every frame so far, as in the thesis).
    scale_frames: frames (evenly strided) used for the median-distance scale.
    seed: seeds the fits and the replay draws.
    """

    image_key: str = "image"
    proprio_key: str | None = None
    proprio_scale: float = 0.1
    context_key: str | None = "n_visited"
    initial_epochs: int = 100
    finetune_epochs: int = 1
    finetune_frames: int | None = None
    scale_frames: int = 400
    seed: int = 0


@dataclass(frozen=True)
class LatentDynamicsConfig:
    """GP dynamics Δz = f(z / scale, a / action_scale) with an RBF kernel (lengthscale 1 in those units).

    Args:
        action_scale: divides the action (its step size makes an action change as "far" as a typical frame
            change).
        signal_var: prior variance of Δz / scale (one step moves the latent a small part of the typical
            distance between frames; a unit prior lets the posterior mean swing far between training points).
        noise_var: observation noise of Δz / scale.
        max_points: training points kept.
    """

    action_scale: float = 0.02
    signal_var: float = 0.01
    noise_var: float = 1e-3
    max_points: int = 1500


class LatentDynamics:
    """One-step latent dynamics as a GP posterior mean: ``predict(z (n, d), a (n, d_a)) -> z_next (n, d)``."""

    def __init__(self, config: LatentDynamicsConfig | None = None) -> None:
        self.config = config or LatentDynamicsConfig()
        self.scale = 1.0
        self._gp: GPPolicy | None = None

    @property
    def fitted(self) -> bool:
        return self._gp is not None and self._gp.fitted

    def _inputs(self, z: np.ndarray, a: np.ndarray) -> np.ndarray:
        return np.hstack([np.asarray(z, np.float64) / self.scale, np.asarray(a, np.float64) / self.config.action_scale])

    def fit(self, z: np.ndarray, a: np.ndarray, z_next: np.ndarray, scale: float) -> LatentDynamics:
        """Fit on transitions z (n, d), a (n, d_a), z_next (n, d); ``scale`` is the latent length unit."""
        if not (len(z) == len(a) == len(z_next)) or len(z) == 0:
            raise InvalidInputError(f"LatentDynamics.fit needs n >= 1 aligned transitions, got {len(z)}, {len(a)}, "
                                    f"{len(z_next)}")
        self.scale = float(scale)
        gp_cfg = GPPolicyConfig(lengthscale=1.0, signal_var=self.config.signal_var, noise_var=self.config.noise_var,
                                max_points=self.config.max_points, max_action_norm=None)
        self._gp = GPPolicy(gp_cfg).fit(self._inputs(z, a), (np.asarray(z_next) - np.asarray(z)) / self.scale)
        return self

    def predict(self, z: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Predicted next latents (n, d)."""
        if self._gp is None:
            raise RuntimeError("LatentDynamics is not fitted")
        return np.asarray(z, np.float64) + self.scale * self._gp.predict(self._inputs(z, a))


def median_distance(z: np.ndarray, max_points: int) -> float:
    """Median pairwise Euclidean distance of (an evenly strided subsample of) z (n, d); 1.0 if undefined."""
    if len(z) > max_points:
        z = z[np.linspace(0, len(z) - 1, max_points).round().astype(int)]
    sq = (z * z).sum(1)
    d2 = np.maximum(sq[:, None] + sq[None] - 2 * z @ z.T, 0.0)
    iu = np.triu_indices(len(z), 1)
    med = float(np.sqrt(np.median(d2[iu]))) if len(iu[0]) else 0.0
    return med if med > 1e-9 else 1.0


class LatentStateMaps:
    """StateMaps over an image encoder that is refitted after each demonstration (see module docstring).

    Encodings are cached by image content until the next refit, so re-reading the dataset after a refit
    encodes each frame once.
    """

    def __init__(self, encoder: ImageEncoder, config: LatentMapsConfig | None = None,
                 dynamics: LatentDynamics | None = None) -> None:
        self.encoder = encoder
        self.config = config or LatentMapsConfig()
        self.dynamics = dynamics
        self.scale = 1.0
        self.n_refits = 0
        self.fit_records: list[Any] = []
        self._cache: dict[bytes, np.ndarray] = {}

    def state_maps(self) -> StateMaps:
        """The :class:`StateMaps` for :func:`~skillweave.interact.lfii.run_lfii`."""
        return StateMaps(policy_input=self.policy_input, node_state=self.node_state, refit=self.refit)

    def _images(self, obs: Observations) -> np.ndarray:
        if not isinstance(obs, dict) or self.config.image_key not in obs:
            raise InvalidInputError(f"latent state maps need dict observations with key {self.config.image_key!r}")
        return np.asarray(obs[self.config.image_key])

    def latents(self, images: np.ndarray) -> np.ndarray:
        """Encoder means for images (T, H, W, 3) → (T, d), through the content cache."""
        if self.n_refits == 0:
            raise RuntimeError("the latent maps are not fitted yet (they fit after the initial demonstrations)")
        keys = [hashlib.blake2b(im.tobytes(), digest_size=16).digest() for im in images]
        todo = [i for i, k in enumerate(keys) if k not in self._cache]
        if todo:
            z = self.encoder.encode(images[todo])
            for i, zi in zip(todo, z):
                self._cache[keys[i]] = zi
        if not keys:
            return self.encoder.encode(images)  # (0, d)
        return np.stack([self._cache[k] for k in keys])

    def node_state(self, obs: Observations) -> np.ndarray:
        """Nodes live in the latent: (T, d) means."""
        return self.latents(self._images(obs))

    def policy_input(self, obs: Observations) -> np.ndarray:
        """[z / scale, proprioception / proprio_scale, context], the last two if configured: (T, d_in)."""
        cols = [self.latents(self._images(obs)) / self.scale]
        cfg = self.config
        if cfg.proprio_key is not None:
            cols.append(np.asarray(obs[cfg.proprio_key], np.float64).reshape(len(cols[0]), -1) / cfg.proprio_scale)
        if cfg.context_key is not None:
            cols.append(np.asarray(obs[cfg.context_key], dtype=np.float64).reshape(len(cols[0]), -1))
        return np.hstack(cols)

    def refit(self, demos: Sequence[Demonstration]) -> bool:
        """Fit (first call) or fine-tune the encoder on the demonstrations' frames; rescale; refit dynamics."""
        cfg = self.config
        frames = [self._images(d.observations) for d in demos]
        seed = cfg.seed + 1009 * self.n_refits
        if self.n_refits == 0:
            record = self.encoder.fit(np.concatenate(frames), epochs=cfg.initial_epochs, seed=seed)
        else:
            new, old = frames[-1], np.concatenate(frames[:-1])
            if cfg.finetune_frames is not None and len(new) + len(old) > cfg.finetune_frames:
                n_old = max(cfg.finetune_frames - len(new), 0)
                pick = np.random.default_rng(seed).choice(len(old), size=min(n_old, len(old)), replace=False)
                old = old[np.sort(pick)]
            record = self.encoder.fine_tune(np.concatenate([old, new]), epochs=cfg.finetune_epochs, seed=seed)
        self.fit_records.append(record)
        self.n_refits += 1
        self._cache.clear()
        z_all = self.latents(np.concatenate(frames))
        self.scale = median_distance(z_all, cfg.scale_frames)
        if self.dynamics is not None:
            self._refit_dynamics(demos)
        return True

    def _refit_dynamics(self, demos: Sequence[Demonstration]) -> None:
        """Transitions (z_t, a_t, z_{t+1}) of the steps without interventions (D \\ D_I)."""
        assert self.dynamics is not None
        zs, acts, nxt = [], [], []
        for d in demos:
            keep = np.flatnonzero(~d.intervened)
            z = self.node_state(d.observations)
            zs.append(z[keep])
            acts.append(d.executed[keep])
            nxt.append(z[keep + 1])
        self.dynamics.fit(np.concatenate(zs), np.concatenate(acts), np.concatenate(nxt), self.scale)


__all__ = [
    "ImageEncoder",
    "LatentDynamics",
    "LatentDynamicsConfig",
    "LatentMapsConfig",
    "LatentStateMaps",
    "median_distance",
]
