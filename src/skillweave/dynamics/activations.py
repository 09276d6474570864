"""Recorded skill activations: where each started and ended, how it ended, how long it took, and the path.

This is the data every per-skill model family fits: step models read the per-step transitions of the
paths, outcome models and retrieval read (start → end, status, duration). Saved as one safetensors file
(paths concatenated with their offsets) — no pickles.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.files import write_atomic
from skillweave.core.interfaces import OutcomeStatus, StateSpec
from skillweave.core.skill import SkillStatus
from skillweave.core.validation import InvalidInputError

_STATUS_OF = {
    SkillStatus.SUCCESS: OutcomeStatus.SUCCESS,
    SkillStatus.FAILURE: OutcomeStatus.FAILURE,
    SkillStatus.VIOLATION: OutcomeStatus.FAILURE,
    SkillStatus.TIMEOUT: OutcomeStatus.TIMEOUT,
}


def outcome_status(status: SkillStatus) -> OutcomeStatus:
    """The outcome code of a finished activation (a shield stop counts as a failure)."""
    if status not in _STATUS_OF:
        raise InvalidInputError(f"activation status {status} is not a finished status")
    return _STATUS_OF[status]


@dataclass
class Activations:
    """N activations of one skill.

    Args:
        paths: N arrays, each (T_i + 1, d): the planning state at the start and after every step.
        status: (N,) :class:`OutcomeStatus` codes.
        seeds: (N,) the episode seed each activation came from (for splits), -1 if unknown.
    """

    paths: list[np.ndarray]
    status: np.ndarray
    seeds: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def __post_init__(self) -> None:
        self.paths = [np.asarray(p, np.float64) for p in self.paths]
        self.status = np.asarray(self.status, np.int64).reshape(-1)
        if len(self.seeds) == 0:
            self.seeds = np.full(len(self.paths), -1, np.int64)
        self.seeds = np.asarray(self.seeds, np.int64).reshape(-1)
        if not (len(self.paths) == len(self.status) == len(self.seeds)):
            raise InvalidInputError(
                f"Activations: {len(self.paths)} paths, {len(self.status)} statuses and {len(self.seeds)} seeds"
            )
        dims = {p.shape[1] for p in self.paths if p.ndim == 2}
        bad = [i for i, p in enumerate(self.paths) if p.ndim != 2 or len(p) < 1]
        if bad or len(dims) > 1:
            raise InvalidInputError(
                f"Activations: every path must be (T + 1, d) with one d; paths {bad[:5]} are not, dims {sorted(dims)}"
            )
        if not set(np.unique(self.status)) <= {int(s) for s in OutcomeStatus}:
            raise InvalidInputError(f"Activations: unknown status codes {sorted(set(np.unique(self.status)))}")
        for i, p in enumerate(self.paths):
            if not np.isfinite(p).all():
                raise InvalidInputError(f"Activations: path {i} has non-finite planning states")

    def __len__(self) -> int:
        return len(self.paths)

    @property
    def dim(self) -> int:
        if not self.paths:
            raise InvalidInputError("Activations is empty: no dimension")
        return self.paths[0].shape[1]

    @property
    def starts(self) -> np.ndarray:
        """(N, d) start states."""
        return np.stack([p[0] for p in self.paths])

    @property
    def ends(self) -> np.ndarray:
        """(N, d) end states."""
        return np.stack([p[-1] for p in self.paths])

    @property
    def durations(self) -> np.ndarray:
        """(N,) steps each activation ran."""
        return np.array([len(p) - 1 for p in self.paths], np.float64)

    def failure_rate(self) -> float:
        return float(np.mean(self.status == OutcomeStatus.FAILURE)) if len(self) else float("nan")

    def transitions(self, pad_to: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One-step transitions (s_t, s_{t+1}), each (M, d), for step models.

        With ``pad_to = n``, every path shorter than n steps is extended by holding its end state, so a step
        model rolled n steps learns that the world stays where the skill left it once the skill has ended
        (the thesis's D_ω includes the skill's own termination).
        """
        src, dst = [], []
        for p in self.paths:
            if pad_to is not None and len(p) - 1 < pad_to:
                p = np.concatenate([p, np.repeat(p[-1:], pad_to - (len(p) - 1), 0)])
            if len(p) >= 2:
                src.append(p[:-1])
                dst.append(p[1:])
        if not src:
            raise InvalidInputError("Activations.transitions: no path has a step")
        return np.concatenate(src), np.concatenate(dst)

    def select(self, idx: np.ndarray | Sequence[int]) -> Activations:
        idx = np.asarray(idx, np.int64)
        return Activations([self.paths[i] for i in idx], self.status[idx], self.seeds[idx])

    @classmethod
    def concat(cls, parts: Sequence[Activations]) -> Activations:
        return cls([p for a in parts for p in a.paths],
                   np.concatenate([a.status for a in parts]) if parts else np.zeros(0, np.int64),
                   np.concatenate([a.seeds for a in parts]) if parts else np.zeros(0, np.int64))

    # -- persistence -------------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The stored layout: ``states`` (Σ(T_i + 1), d) paths concatenated, ``lengths`` (N,), ``status`` (N,),
        ``seeds`` (N,)."""
        lengths = np.array([len(p) for p in self.paths], np.int64)
        flat = np.concatenate(self.paths) if self.paths else np.zeros((0, 1))
        return {"states": flat, "lengths": lengths, "status": self.status, "seeds": self.seeds}

    @classmethod
    def from_arrays(cls, t: dict[str, np.ndarray], where: str) -> Activations:
        """Inverse of :meth:`to_arrays`; missing arrays or lengths that do not add up to the states are an
        :class:`InvalidInputError` naming ``where``."""
        missing = {"states", "lengths", "status", "seeds"} - set(t)
        if missing:
            raise InvalidInputError(f"{where}: activations file lacks {sorted(missing)}")
        lengths = t["lengths"]
        if lengths.ndim != 1 or t["states"].ndim != 2 or lengths.sum() != len(t["states"]) or (lengths < 1).any():
            raise InvalidInputError(f"{where}: path lengths {lengths.sum()} do not match {len(t['states'])} states")
        paths = np.split(t["states"], np.cumsum(lengths)[:-1]) if len(lengths) else []
        try:
            return cls(list(paths), t["status"], t["seeds"])
        except InvalidInputError as e:
            raise InvalidInputError(f"{where}: {e}") from e

    def save(self, path: str | Path) -> Path:
        """Write one safetensors file (:meth:`to_arrays`)."""
        from safetensors.numpy import save_file

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_atomic(path, lambda tmp: save_file(self.to_arrays(), str(tmp)))

    @classmethod
    def load(cls, path: str | Path) -> Activations:
        from safetensors import SafetensorError
        from safetensors.numpy import load_file

        try:
            t = load_file(str(path))
        except (SafetensorError, OSError) as e:
            raise InvalidInputError(f"{path}: not a readable activations file ({e})") from e
        return cls.from_arrays(t, str(path))


def spec_from_json(doc: Any, where: str) -> StateSpec:
    """The :class:`StateSpec` a model's ``config.json`` stores (``spec``); a malformed one is an
    :class:`InvalidInputError` naming ``where``."""
    try:
        return StateSpec.from_json(doc)
    except (KeyError, TypeError, ValueError, AttributeError, InvalidInputError) as e:
        raise InvalidInputError(f"{where}: 'spec' is not a state spec {{dim, binary, categorical}} ({e!r})") from e


def save_activation_log(log: dict[str, Activations], folder: str | Path) -> Path:
    """Write one ``<skill>.safetensors`` per skill into ``folder``."""
    folder = Path(folder)
    for name, acts in log.items():
        acts.save(folder / f"{name}.safetensors")
    return folder


def load_activation_log(folder: str | Path) -> dict[str, Activations]:
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidInputError(f"{folder}: no activation log folder")
    return {p.stem: Activations.load(p) for p in sorted(folder.glob("*.safetensors"))}
