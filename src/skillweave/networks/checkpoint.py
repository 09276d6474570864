"""Checkpoints as ``config.json`` + ``model.safetensors`` (never pickles), with clear mismatch errors.

One contract for every model: a :class:`Checkpointable` subclass names its ``kind`` (``class
GoalScoreEstimator(Checkpointable, kind="GoalScoreEstimator")``), says what it stores
(:meth:`~Checkpointable.checkpoint_data`: the JSON settings, the tensors and, if it has any, its
normalisation statistics) and how to rebuild itself from a verified :class:`Checkpoint`
(:meth:`~Checkpointable.from_checkpoint`, which checks the statistics against the model's dimensions);
``save(dir)`` / ``load(dir)`` are the base's. :func:`load_checkpoint` reads ``config.json``'s ``kind`` and
dispatches to the registered class, so a folder of checkpoints loads without knowing what each holds.

Layout: ``config.json`` (``kind``, the model's settings, content hashes), ``model.safetensors`` and, for
models with input statistics, ``normalization.json``. Integrity: ``config.json`` stores the sha256 of
``model.safetensors`` (and of ``normalization.json``); loading recomputes them, so a truncated or bit-flipped file is an
:class:`InvalidInputError` naming it rather than NaN outputs. Checkpoints written before the hashes
existed load with a warning. Every floating-point tensor must be finite. ``config.json`` is written
last and atomically: it is the commit point of a save.
"""

from __future__ import annotations

import importlib
import inspect
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from skillweave.core.files import file_sha256, write_atomic
from skillweave.core.validation import InvalidInputError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
NORMALIZATION_FILE = "normalization.json"
WEIGHTS_HASH_KEY = "weights_sha256"
NORMALIZATION_HASH_KEY = "normalization_sha256"


def _check_hash(path: Path, config: dict[str, Any], key: str) -> None:
    want = config.pop(key, None)
    if want is None:
        warnings.warn(
            f"{path}: config.json stores no {key} (checkpoint saved before content hashes); "
            "its integrity is not checked. Save it again to add one.",
            stacklevel=3,
        )
        return
    got = file_sha256(path)
    if got != want:
        raise InvalidInputError(
            f"{path} is corrupt or was changed after saving: its sha256 is {got[:12]}..., "
            f"config.json records {str(want)[:12]}... (truncated copy or flipped bits?)"
        )

C = TypeVar("C")


def save_checkpoint(directory: str | Path, kind: str, config: dict[str, Any], tensors: dict[str, torch.Tensor]) -> Path:
    """Write ``config.json`` (with ``kind``) and ``model.safetensors`` into ``directory``; returns it."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    flat = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    write_atomic(d / WEIGHTS_FILE, lambda tmp: save_file(flat, str(tmp)))
    meta = {"kind": kind, **config, WEIGHTS_HASH_KEY: file_sha256(d / WEIGHTS_FILE)}
    write_atomic(d / CONFIG_FILE, json.dumps(meta, indent=2))
    return d


def read_checkpoint(
    directory: str | Path, kind: str, untyped_ok: bool = False
) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint written by :func:`save_checkpoint`: ``(config, tensors)``.

    Checks the files exist, ``kind`` matches, the weights file's sha256 matches ``config.json`` and every
    floating-point tensor is finite; each failure is an :class:`InvalidInputError` naming the file.
    ``untyped_ok`` accepts a ``config.json`` without ``kind`` (models saved before they used this module).
    """
    d = Path(directory)
    for name in (CONFIG_FILE, WEIGHTS_FILE):
        if not (d / name).is_file():
            raise InvalidInputError(f"checkpoint {d} has no {name}; expected {CONFIG_FILE} + {WEIGHTS_FILE}")
    config = read_json(d / CONFIG_FILE)
    if not isinstance(config, dict):
        raise InvalidInputError(f"{d / CONFIG_FILE} must hold a JSON object, got {type(config).__name__}")
    if untyped_ok and "kind" not in config:
        config["kind"] = kind
    if config.get("kind") != kind:
        raise InvalidInputError(f"checkpoint {d} holds a {config.get('kind')!r}, expected a {kind!r}")
    config.pop("kind")
    _check_hash(d / WEIGHTS_FILE, config, WEIGHTS_HASH_KEY)
    try:
        tensors = load_file(str(d / WEIGHTS_FILE))
    except (SafetensorError, OSError, ValueError, RuntimeError) as e:
        raise InvalidInputError(f"{d / WEIGHTS_FILE} is not a readable safetensors file (truncated?): {e}") from e
    for name, t in tensors.items():
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            n_bad = int((~torch.isfinite(t)).sum())
            raise InvalidInputError(f"{d / WEIGHTS_FILE}: tensor {name!r} holds {n_bad} NaN/inf value(s)")
    return config, tensors


def read_json(path: Path) -> Any:
    """Parse a JSON file; unreadable or invalid JSON is an :class:`InvalidInputError` naming the file."""
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InvalidInputError(f"{path} is not valid JSON: {e}") from e


def load_state_strict(module: nn.Module, tensors: dict[str, torch.Tensor], where: str, prefix: str = "") -> None:
    """Load ``tensors[prefix + key]`` into ``module``, naming every missing, unexpected or misshaped weight."""
    own = module.state_dict()
    sub = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
    missing = sorted(set(own) - set(sub))
    unexpected = sorted(set(sub) - set(own))
    shapes = [
        f"{k}: config gives {tuple(own[k].shape)}, weights have {tuple(v.shape)}"
        for k, v in sub.items()
        if k in own and tuple(own[k].shape) != tuple(v.shape)
    ]
    if missing or unexpected or shapes:
        parts = []
        if shapes:
            parts.append("shape mismatch " + "; ".join(shapes[:4]))
        if missing:
            parts.append(f"missing weights {missing[:4]}")
        if unexpected:
            parts.append(f"unexpected weights {unexpected[:4]}")
        raise InvalidInputError(f"{where}: config.json does not match model.safetensors ({', '.join(parts)})")
    module.load_state_dict(sub)


# -- the one contract: Checkpointable + a kind registry ----------------------------------------------------
@dataclass
class CheckpointData:
    """What a model stores: ``config`` (JSON-able settings, written at the top level of ``config.json``
    beside ``kind``), ``tensors`` (``model.safetensors``) and ``normalization`` (JSON-able input
    statistics for ``normalization.json``; ``None``: the model has none)."""

    config: dict[str, Any]
    tensors: dict[str, torch.Tensor]
    normalization: Any = None


@dataclass
class Checkpoint:
    """A checkpoint read back and verified (files present, kind, content hashes, finite tensors).

    ``config`` is ``config.json`` without ``kind`` and the hashes; ``normalization`` the parsed
    ``normalization.json`` (``None`` for models without one). The helpers name the file in every error.
    """

    directory: Path
    kind: str
    config: dict[str, Any]
    tensors: dict[str, torch.Tensor]
    normalization: Any = None

    @property
    def config_file(self) -> Path:
        """``directory / config.json`` (for error messages)."""
        return self.directory / CONFIG_FILE

    def settings(self, config_cls: type[C], key: str | None = "config") -> C:
        """``config_cls(**config[key])`` (``key=None``: the whole top-level config); unknown or missing
        settings, a value of the wrong JSON type (``"hidden": "64"``) and a value the class rejects are an
        :class:`InvalidInputError` naming ``config.json`` (and the setting, where it is one)."""
        where = f"{self.config_file}" + ("" if key is None else f" [{key!r}]")
        raw = self.config if key is None else self.config.get(key)
        if not isinstance(raw, dict):
            raise InvalidInputError(f"{where}: the {self.kind}'s settings must be a JSON object, got {raw!r:.60}")
        annotations = _annotations(config_cls)
        for name, value in raw.items():
            allowed = _json_types(annotations.get(name))
            if allowed is None:
                continue
            if not isinstance(value, allowed) or (isinstance(value, bool) and bool not in allowed):
                kinds = " or ".join(sorted({t.__name__ for t in allowed}))
                raise InvalidInputError(f"{where}: setting {name!r} of a {self.kind} must be {kinds}, "
                                        f"got {value!r:.60}")
        try:
            return config_cls(**raw)  # type: ignore[arg-type]
        except (TypeError, KeyError, ValueError, InvalidInputError) as e:
            raise InvalidInputError(f"{where} has unknown, missing or invalid settings (a {self.kind}): {e}") from e

    def tensor(self, name: str, shape: tuple[int, ...]) -> torch.Tensor:
        """Tensor ``name`` of ``model.safetensors``, which must have ``shape`` (what the config implies)."""
        got = tuple(self.tensors[name].shape) if name in self.tensors else "missing"
        if got != tuple(shape):
            raise InvalidInputError(
                f"{self.kind} checkpoint {self.directory}: config.json implies {name} of shape {tuple(shape)}, "
                f"{WEIGHTS_FILE} has {got}"
            )
        return self.tensors[name]

    def stat(self, key: str, n: int, positive: bool = False) -> np.ndarray:
        """Statistic ``key`` of ``normalization.json``: ``n`` finite values (the model's dimension), all
        > 0 with ``positive`` (a scale); float32 array, shape (n,)."""
        norm = self.normalization if isinstance(self.normalization, dict) else {}
        v = np.asarray(norm.get(key, []), np.float32)
        if v.shape != (n,) or not np.isfinite(v).all() or (positive and (v <= 0).any()):
            raise InvalidInputError(f"{self.kind} checkpoint {self.directory}/{NORMALIZATION_FILE}: {key} must be "
                                    f"{n} finite values{' > 0' if positive else ''}, got {v.tolist()[:6]}")
        return v


def _annotations(cls: type) -> dict[str, Any]:
    """Parameter annotations of ``cls(...)`` (strings under ``from __future__ import annotations``)."""
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return {}
    return {n: p.annotation for n, p in params.items() if p.annotation is not inspect.Parameter.empty}


_JSON_TYPES: dict[str, tuple[type, ...]] = {
    "int": (int,), "float": (int, float), "str": (str,), "bool": (bool,), "None": (type(None),),
    "tuple": (list, tuple), "list": (list, tuple), "dict": (dict,),
}


def _json_types(annotation: Any) -> tuple[type, ...] | None:
    """The JSON value types a setting annotated ``annotation`` may hold; ``None``: not checked (any
    annotation other than unions of int, float, str, bool, None, tuple/list[...] and dict[...])."""
    if not isinstance(annotation, str):
        return None
    out: list[type] = []
    top, depth = [""], 0
    for ch in annotation:  # split on the top-level "|" only (not inside dict[str, int | None])
        depth += (ch == "[") - (ch == "]")
        if ch == "|" and depth == 0:
            top.append("")
        else:
            top[-1] += ch
    for part in top:
        base = part.strip().split("[", 1)[0]
        if base not in _JSON_TYPES:
            return None
        out += _JSON_TYPES[base]
    return tuple(out)


_KINDS: dict[str, type] = {}
#: Kinds the library defines, by ``module:class``: :func:`load_checkpoint` imports a kind's module on first use,
#: so a checkpoint loads in a process that has not imported its model yet.
BUILTIN_KINDS: dict[str, str] = {
    "GoalScoreEstimator": "skillweave.scoring.gse:GoalScoreEstimator",
    "NeuralPolicy": "skillweave.skills.neural:NeuralPolicy",
    "NeuralPolicyEnsemble": "skillweave.skills.neural:NeuralPolicyEnsemble",
    "DMPModel": "skillweave.skills.dmp:DMPModel",
    "SpecificationModel": "skillweave.specify.model:SpecificationModel",
    "MLPDynamics": "skillweave.dynamics.mlp:MLPDynamics",
    "MLPOutcomeModel": "skillweave.dynamics.outcome:MLPOutcomeModel",
    "RetrievalModel": "skillweave.dynamics.retrieval:RetrievalModel",
    "VAE": "skillweave.representation.vae:VAE",
    "ImageVAE": "skillweave.representation.image_vae:ImageVAE",
}


def register_kind(kind: str, cls: type) -> None:
    """Register ``cls`` (with a ``load(directory)`` classmethod) as the loader of checkpoints of ``kind``."""
    known = _KINDS.get(kind)
    if known is not None and known.__qualname__ != cls.__qualname__:
        raise ValueError(f"checkpoint kind {kind!r} is already registered to {known.__module__}.{known.__qualname__}")
    _KINDS[kind] = cls


def checkpoint_kinds() -> list[str]:
    """Every kind :func:`load_checkpoint` can load (registered or built in), sorted."""
    return sorted(set(_KINDS) | set(BUILTIN_KINDS))


def model_class(kind: str) -> type:
    """The class that loads checkpoints of ``kind`` (importing a built-in kind's module if needed)."""
    if kind not in _KINDS and kind in BUILTIN_KINDS:
        module, name = BUILTIN_KINDS[kind].split(":")
        cls = getattr(importlib.import_module(module), name)
        _KINDS.setdefault(kind, cls)
    if kind not in _KINDS:
        raise InvalidInputError(
            f"no model is registered for checkpoint kind {kind!r}; known: {', '.join(checkpoint_kinds())}"
        )
    return _KINDS[kind]


def is_saved(directory: str | Path) -> bool:
    """Whether ``directory`` holds a finished checkpoint: ``config.json`` is written last (the commit point),
    so a save cut off by a crash leaves a folder without it, which this reports as not saved."""
    return (Path(directory) / CONFIG_FILE).is_file()


def load_checkpoint(directory: str | Path) -> Any:
    """Load whatever model the checkpoint in ``directory`` holds: ``config.json``'s ``kind`` picks the class."""
    d = Path(directory)
    if not (d / CONFIG_FILE).is_file():
        raise InvalidInputError(f"checkpoint {d} has no {CONFIG_FILE}")
    config = read_json(d / CONFIG_FILE)
    found = config.get("kind") if isinstance(config, dict) else None
    if not isinstance(found, str):
        raise InvalidInputError(f"{d / CONFIG_FILE} names no model kind (saved before kinds?); "
                                "load it with its model class's load()")
    return model_class(found).load(d)


T = TypeVar("T", bound="Checkpointable")


class Checkpointable:
    """Base of every saved model: ``save(dir)`` / ``load(dir)`` through one format and the kind registry.

    Subclasses pass ``kind="Name"`` in the class statement (registering it), implement
    :meth:`checkpoint_data` and :meth:`from_checkpoint`, and set ``checkpoint_normalization = True`` when
    they store input statistics (then ``normalization.json`` must exist and its hash match on load).
    ``checkpoint_untyped_ok``: accept a ``config.json`` without ``kind`` (saved before kinds).
    """

    checkpoint_kind: ClassVar[str]
    checkpoint_normalization: ClassVar[bool] = False
    checkpoint_untyped_ok: ClassVar[bool] = False

    def __init_subclass__(cls, kind: str | None = None, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if kind is not None:
            cls.checkpoint_kind = kind
            register_kind(kind, cls)

    def checkpoint_data(self) -> CheckpointData:
        """What :meth:`save` writes."""
        raise NotImplementedError(f"{type(self).__name__} does not define checkpoint_data()")

    @classmethod
    def from_checkpoint(cls: type[T], checkpoint: Checkpoint) -> T:
        """Rebuild the model from a verified checkpoint; check its statistics against its dimensions."""
        raise NotImplementedError(f"{cls.__name__} does not define from_checkpoint()")

    def save(self, directory: str | Path) -> Path:
        """Write ``config.json`` (kind, settings, hashes), ``model.safetensors`` (+ ``normalization.json``)."""
        return write_checkpoint(directory, self.checkpoint_kind, self.checkpoint_data())

    @classmethod
    def load(cls: type[T], directory: str | Path) -> T:
        """Load a checkpoint of this class's kind; every mismatch is an :class:`InvalidInputError`."""
        return cls.from_checkpoint(
            open_checkpoint(directory, cls.checkpoint_kind, cls.checkpoint_normalization, cls.checkpoint_untyped_ok)
        )


def write_checkpoint(directory: str | Path, kind: str, data: CheckpointData) -> Path:
    """Write ``data`` as a checkpoint of ``kind``: ``normalization.json`` first (if any), then the weights,
    then ``config.json`` with both hashes (the commit point)."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    config = dict(data.config)
    if data.normalization is not None:
        write_atomic(d / NORMALIZATION_FILE, json.dumps(data.normalization, indent=2))
        config[NORMALIZATION_HASH_KEY] = file_sha256(d / NORMALIZATION_FILE)
    return save_checkpoint(d, kind, config, data.tensors)


def open_checkpoint(directory: str | Path, kind: str, normalization: bool = False,
                    untyped_ok: bool = False) -> Checkpoint:
    """Read and verify a checkpoint of ``kind`` (with ``normalization.json`` when ``normalization``)."""
    d = Path(directory)
    config, tensors = read_checkpoint(d, kind, untyped_ok)
    stats = None
    if normalization:
        if not (d / NORMALIZATION_FILE).is_file():
            raise InvalidInputError(f"checkpoint {d} has no {NORMALIZATION_FILE} (normalisation stats)")
        _check_hash(d / NORMALIZATION_FILE, config, NORMALIZATION_HASH_KEY)
        stats = read_json(d / NORMALIZATION_FILE)
    return Checkpoint(d, kind, config, tensors, stats)
