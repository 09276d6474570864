"""Checkpoints as ``config.json`` + ``model.safetensors`` (never pickles), with clear mismatch errors."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any, TypeVar

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from skillweave.core.validation import InvalidInputError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
NORMALIZATION_FILE = "normalization.json"

C = TypeVar("C")


def save_checkpoint(directory: str | Path, kind: str, config: dict[str, Any], tensors: dict[str, torch.Tensor]) -> Path:
    """Write ``config.json`` (with ``kind``) and ``model.safetensors`` into ``directory``; returns it."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    flat = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    tmp = d / (WEIGHTS_FILE + ".tmp")
    save_file(flat, str(tmp))
    os.replace(tmp, d / WEIGHTS_FILE)
    (d / CONFIG_FILE).write_text(json.dumps({"kind": kind, **config}, indent=2))
    return d


def load_checkpoint(directory: str | Path, kind: str) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint written by :func:`save_checkpoint`; checks the files exist and ``kind`` matches."""
    d = Path(directory)
    for name in (CONFIG_FILE, WEIGHTS_FILE):
        if not (d / name).is_file():
            raise InvalidInputError(f"checkpoint {d} has no {name}; expected {CONFIG_FILE} + {WEIGHTS_FILE}")
    try:
        config = json.loads((d / CONFIG_FILE).read_text())
    except json.JSONDecodeError as e:
        raise InvalidInputError(f"{d / CONFIG_FILE} is not valid JSON: {e}") from e
    if config.get("kind") != kind:
        raise InvalidInputError(f"checkpoint {d} holds a {config.get('kind')!r}, expected a {kind!r}")
    config.pop("kind")
    return config, load_file(str(d / WEIGHTS_FILE))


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
    d = save_checkpoint(directory, kind, {"config": dataclasses.asdict(config), **extra}, tensors)
    (d / NORMALIZATION_FILE).write_text(json.dumps(normalization, indent=2))
    return d


def load_model(
    directory: str | Path, kind: str, config_cls: type[C]
) -> tuple[C, dict[str, Any], dict[str, torch.Tensor], Any]:
    """Read a :func:`save_model` checkpoint: ``(config, extra, tensors, normalization)``.

    Unknown or missing config fields and a missing ``normalization.json`` raise InvalidInputError.
    """
    d = Path(directory)
    meta, tensors = load_checkpoint(d, kind)
    try:
        config = config_cls(**meta.pop("config"))
    except (TypeError, KeyError) as e:
        raise InvalidInputError(f"{d / CONFIG_FILE} has unknown or missing {kind} settings: {e}") from e
    if not (d / NORMALIZATION_FILE).is_file():
        raise InvalidInputError(f"checkpoint {d} has no {NORMALIZATION_FILE} (normalisation stats)")
    return config, meta, tensors, json.loads((d / NORMALIZATION_FILE).read_text())
