"""The gear assembly's planning state: [z_head, z_wrist, z_insert], all continuous.

z_head and z_wrist are two whole-task VAE latents (``representation.vae``) of the head and wrist cameras;
z_insert is the CNN insert policy's own VAE latent of the wrist image (thesis §3.4.2: the GSE "operates on
the latent space of the particular policy"); it resolves the last millimetres of the insertion, which the
whole-task VAEs blur (their GSE saturates before the gear is seated). The two per-camera goal scorers read
:meth:`GearStateEncoder.head_slice` and :meth:`GearStateEncoder.wrist_slice`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from skillweave.core.episode import image_key
from skillweave.core.interfaces import StateSpec

HEAD, WRIST = image_key("head"), image_key("wrist")


class GearStateEncoder:
    """Observation → planning state (d,) = [z_head (8), z_wrist (8), z_insert (16)] with the default models.

    Args:
        vae_head / vae_wrist: VAEs with ``encode(images (N, H, W, 3)) -> (N, latent_dim)``.
        insert_policy: the CNN insert policy (``NeuralPolicy``), whose ``encode`` gives its own latent.
    """

    def __init__(self, vae_head: Any, vae_wrist: Any, insert_policy: Any) -> None:
        self.vae_head, self.vae_wrist, self.insert_policy = vae_head, vae_wrist, insert_policy

    def encode(self, observation: Any) -> np.ndarray:
        return self.encode_frames(observation[HEAD][None], observation[WRIST][None])[0].astype(np.float64)

    def encode_frames(self, head: np.ndarray, wrist: np.ndarray) -> np.ndarray:
        """Planning states of frame pairs: (N, H, W, 3) each → (N, d)."""
        return np.concatenate([self.vae_head.encode(head), self.vae_wrist.encode(wrist),
                               self.insert_policy.encode(wrist)], 1)

    def head_slice(self) -> slice:
        return slice(0, self.vae_head.latent_dim)

    def wrist_slice(self) -> slice:
        return slice(self.vae_head.latent_dim, None)

    @property
    def spec(self) -> StateSpec:
        """Every dimension is a continuous latent."""
        return StateSpec(self.vae_head.latent_dim + self.vae_wrist.latent_dim + self.insert_policy.config.latent_dim)
