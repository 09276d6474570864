"""Retrieval of recorded activations as a skill model: follow a whole recorded activation from the nearest
recorded starts.

A prediction from state s draws one of the k recorded activations whose start is nearest to s (distance in
units of the starts' per-dimension std) and follows it, blending from s into the recording:
ŝ_t = r_t + (1 − t/n)(s − r_0) on continuous dimensions, so it begins at s and ends at the recorded end
r_n; binary and categorical dimensions take the recorded values. Whole activations are followed rather than
chaining one-step transitions of different rollouts, so a skill's failure modes survive into the
prediction (with 3 failed of 10 recorded moves, ≈ 30% of the samples end where a failed move ended), and
ending on recorded states keeps predictions on the data the goal scorer was trained on. With its status
and duration, it is an outcome model too.
"""

from __future__ import annotations

import numpy as np
import torch

from skillweave.core.interfaces import OutcomeSample, StateSpec
from skillweave.core.validation import InvalidInputError
from skillweave.dynamics.activations import Activations, spec_from_json
from skillweave.networks.checkpoint import WEIGHTS_FILE, Checkpoint, Checkpointable, CheckpointData


class RetrievalModel(Checkpointable, kind="RetrievalModel"):
    """k-nearest-start retrieval of one skill's recorded activations (``Dynamics`` and ``OutcomeModel``).

    Args:
        activations: the skill's recorded activations (at least one).
        n_phases: n; each path is resampled at n + 1 evenly spaced phases, so one prediction of n steps
            covers the whole activation whatever its length.
        k: neighbours drawn from; samples are stratified over them (S a multiple of k weighs each equally).
        spec: discrete dimensions (not blended); ``None``: all continuous.
    """

    def __init__(self, activations: Activations, n_phases: int, k: int = 5, spec: StateSpec | None = None) -> None:
        if len(activations) == 0:
            raise InvalidInputError("RetrievalModel needs at least one recorded activation")
        if n_phases < 1 or k < 1:
            raise InvalidInputError(f"RetrievalModel needs n_phases >= 1 and k >= 1, got {n_phases}, {k}")
        self.activations, self.n_phases, self.k = activations, n_phases, k
        d = activations.dim
        self.spec = spec or StateSpec(d)
        if self.spec.dim != d:
            raise InvalidInputError(f"RetrievalModel: StateSpec.dim {self.spec.dim} != activations' d {d}")
        self.blend = np.zeros(d)
        self.blend[list(self.spec.continuous)] = 1.0
        phases = []
        for p in activations.paths:
            idx = np.linspace(0, len(p) - 1, n_phases + 1).round().astype(int)
            phases.append(p[idx])
        self.phases = np.stack(phases)  # (R, n + 1, d)
        self.starts = self.phases[:, 0]
        self.scale = self.starts.std(0) + 1e-6
        self.status = activations.status
        self.durations = activations.durations

    def _neighbours(self, states: np.ndarray, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        s = np.asarray(states, np.float64)
        if s.ndim != 2 or s.shape[1] != self.starts.shape[1]:
            raise InvalidInputError(f"retrieval states must have shape (B, {self.starts.shape[1]}), got {s.shape}")
        dist = (((s[:, None, :] - self.starts[None]) / self.scale) ** 2).sum(-1)
        nn = np.argsort(dist, 1, kind="stable")[:, : min(self.k, len(self.starts))]
        # stratified draw: sample j takes neighbour (j + offset) mod k, so skills compared from the same
        # state are compared on the same recorded starts
        kk = nn.shape[1]
        col = (np.arange(n_samples)[None, :] + rng.integers(0, kk, (len(s), 1))) % kk
        return np.take_along_axis(nn, col, 1)  # (B, S)

    def sample(self, states: np.ndarray, n_steps: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """(B, d) → (B, S, n_steps, d); a horizon longer than ``n_phases`` holds the activation's end."""
        s = np.asarray(states, np.float64)
        pick = self._neighbours(s, n_samples, rng)
        n = self.n_phases
        t = np.minimum(np.arange(1, n_steps + 1), n)
        keep = (1.0 - t / n)[None, None, :, None] * self.blend  # weight of the current state's own deviation
        dev = s[:, None, None, :] - self.starts[pick][:, :, None, :]
        return self.phases[pick][:, :, t] + keep * dev

    def sample_outcome(self, states: np.ndarray, n_samples: int, rng: np.random.Generator) -> OutcomeSample:
        pick = self._neighbours(states, n_samples, rng)
        return OutcomeSample(self.phases[pick][:, :, -1].copy(), self.status[pick], self.durations[pick])

    def status_probs(self, states: np.ndarray) -> np.ndarray:
        """(B, d) → (B, 3): the status frequencies among the k nearest recorded starts."""
        pick = self._neighbours(states, min(self.k, len(self.starts)), np.random.default_rng(0))
        return np.stack([(self.status[pick] == c).mean(1) for c in range(3)], 1)

    # -- persistence: Checkpointable --------------------------------------------------------------------
    def checkpoint_data(self) -> CheckpointData:
        """``n_phases``, ``k`` and the spec; the recorded activations (:meth:`Activations.to_arrays`) as tensors."""
        t = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.activations.to_arrays().items()}
        return CheckpointData({"n_phases": self.n_phases, "k": self.k, "spec": self.spec.to_json()}, t)

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint) -> RetrievalModel:
        """The activations must add up and match the spec's dimension; the settings must be integers."""
        cfg, where = checkpoint.config, checkpoint.config_file
        unknown = sorted(set(cfg) - {"n_phases", "k", "spec"})
        if unknown:
            raise InvalidInputError(f"{where}: unexpected settings {unknown} for a RetrievalModel")
        for key in ("n_phases", "k"):
            if not isinstance(cfg.get(key), int) or isinstance(cfg.get(key), bool):
                raise InvalidInputError(f"{where}: setting {key!r} of a RetrievalModel must be int, "
                                        f"got {cfg.get(key)!r}")
        spec = spec_from_json(cfg.get("spec"), str(where))
        acts = Activations.from_arrays({k: v.numpy() for k, v in checkpoint.tensors.items()},
                                       str(checkpoint.directory / WEIGHTS_FILE))
        try:
            return cls(acts, cfg["n_phases"], cfg["k"], spec)
        except InvalidInputError as e:
            raise InvalidInputError(f"RetrievalModel checkpoint {checkpoint.directory}: {e}") from e
