"""Checkpoints as ``config.json`` + ``model.safetensors`` (never pickles), with clear mismatch errors.

Integrity: ``config.json`` stores the sha256 of ``model.safetensors`` (and of ``normalization.json`` for
:func:`save_model`); loading recomputes them, so a truncated or bit-flipped file is an
:class:`InvalidInputError` naming it rather than NaN outputs. Checkpoints written before the hashes
existed load with a warning. Every floating-point tensor must be finite. ``config.json`` is written
last and atomically: it is the commit point of a save.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import warnings
from pathlib import Path
from typing import Any, TypeVar

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from skillweave.core.validation import InvalidInputError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
NORMALIZATION_FILE = "normalization.json"
WEIGHTS_HASH_KEY = "weights_sha256"
NORMALIZATION_HASH_KEY = "normalization_sha256"


def file_sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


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
    tmp = d / (WEIGHTS_FILE + ".tmp")
    save_file(flat, str(tmp))
    os.replace(tmp, d / WEIGHTS_FILE)
    meta = {"kind": kind, **config, WEIGHTS_HASH_KEY: file_sha256(d / WEIGHTS_FILE)}
    _write_atomic(d / CONFIG_FILE, json.dumps(meta, indent=2))
    return d


def load_checkpoint(
    directory: str | Path, kind: str, untyped_ok: bool = False
) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint written by :func:`save_checkpoint`.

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


def save_model(
    directory: str | Path, kind: str, config: Any, tensors: dict[str, torch.Tensor], normalization: Any, **extra: Any
) -> Path:
    """Checkpoint a model with a dataclass ``config``: ``config.json`` (config + ``extra``),
    ``model.safetensors``, and its JSON-able ``normalization`` stats in ``normalization.json`` beside them."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    _write_atomic(d / NORMALIZATION_FILE, json.dumps(normalization, indent=2))
    extra = {**extra, NORMALIZATION_HASH_KEY: file_sha256(d / NORMALIZATION_FILE)}
    return save_checkpoint(d, kind, {"config": dataclasses.asdict(config), **extra}, tensors)


def load_model(
    directory: str | Path, kind: str, config_cls: type[C]
) -> tuple[C, dict[str, Any], dict[str, torch.Tensor], Any]:
    """Read a :func:`save_model` checkpoint: ``(config, extra, tensors, normalization)``.

    Unknown or missing config fields, a missing, corrupt or changed ``normalization.json`` raise
    InvalidInputError; the stats' contents are checked by the model (``FeatureNormalizer.from_dict``).
    """
    d = Path(directory)
    meta, tensors = load_checkpoint(d, kind)
    try:
        config = config_cls(**meta.pop("config"))
    except (TypeError, KeyError) as e:
        raise InvalidInputError(f"{d / CONFIG_FILE} has unknown or missing {kind} settings: {e}") from e
    if not (d / NORMALIZATION_FILE).is_file():
        raise InvalidInputError(f"checkpoint {d} has no {NORMALIZATION_FILE} (normalisation stats)")
    _check_hash(d / NORMALIZATION_FILE, meta, NORMALIZATION_HASH_KEY)
    return config, meta, tensors, read_json(d / NORMALIZATION_FILE)
