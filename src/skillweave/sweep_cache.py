"""Finished sweep cells on disk, so an interrupted sweep resumes instead of starting over.

Each finished cell is stored under a key that hashes the cell function's ``module.qualname`` and its
keyword arguments (canonical JSON; dataclasses by field, arrays by dtype, shape and bytes)::

    <key>.json           the result as JSON, arrays replaced by references; written last (commit point)
    <key>.safetensors    the result's arrays, when it has any; its sha256 is in the JSON

Both files are written to a temporary name and atomically renamed, arrays first, so a kill leaves
either a complete entry or one that is ignored. An entry that does not parse, names another key or
function, or whose arrays do not match the recorded sha256 is a miss (with a warning) and the cell is
computed again. Nothing is unpickled.

Results may be ``None``, bools, ints, floats (NaN/inf included), strings, lists, tuples, dicts and
NumPy arrays or scalars, nested. NumPy scalars come back as Python numbers.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import math
import os
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from safetensors import SafetensorError
from safetensors.numpy import load as load_arrays
from safetensors.numpy import save as save_arrays

from skillweave.core.files import write_atomic
from skillweave.core.validation import InvalidInputError


def _canonical(x: Any, where: str) -> Any:
    """JSON-able form of a cell argument that is equal exactly when the arguments are."""
    if x is None or isinstance(x, (bool, int, str)):
        return x
    if isinstance(x, float):
        return {"float": repr(x)} if not math.isfinite(x) else x
    if isinstance(x, enum.Enum):
        return {"enum": f"{type(x).__qualname__}.{x.name}"}
    if isinstance(x, np.generic):
        return _canonical(x.item(), where)
    if isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        return {"ndarray": [a.dtype.str, list(a.shape), hashlib.sha256(a.tobytes()).hexdigest()]}
    if isinstance(x, os.PathLike):
        return {"path": os.fspath(x)}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        fields = {f.name: _canonical(getattr(x, f.name), f"{where}.{f.name}") for f in dataclasses.fields(x)}
        return {"dataclass": f"{type(x).__module__}.{type(x).__qualname__}", "fields": fields}
    if isinstance(x, (list, tuple)):
        return [_canonical(v, f"{where}[{i}]") for i, v in enumerate(x)]
    if isinstance(x, Mapping):
        return {"mapping": sorted(([_canonical(k, where), _canonical(v, f"{where}[{k!r}]")] for k, v in x.items()),
                                  key=json.dumps)}
    raise TypeError(
        f"sweep cache: cell argument {where} is a {type(x).__name__}, which has no stable content hash; "
        "pass plain values, arrays or dataclasses (or run without cache_dir)"
    )


def cell_key(fn: Callable[..., Any], cell: Mapping[str, Any]) -> str:
    """Stable hex key of ``fn(**cell)``: sha256 of the function's ``module.qualname`` and the arguments."""
    doc = {"fn": _fn_name(fn), "cell": {k: _canonical(v, k) for k, v in sorted(cell.items())}}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def _fn_name(fn: Callable[..., Any]) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def _encode(x: Any, arrays: dict[str, np.ndarray], where: str) -> Any:
    if x is None or isinstance(x, (bool, int, str)):
        return x
    if isinstance(x, float):
        return x  # json writes NaN/Infinity and reads them back
    if isinstance(x, np.ndarray):
        name = f"a{len(arrays)}"
        arrays[name] = np.ascontiguousarray(x)
        return {"__array__": name}
    if isinstance(x, np.generic):
        return _encode(x.item(), arrays, where)
    if isinstance(x, tuple):
        return {"__tuple__": [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(x)]}
    if isinstance(x, list):
        return [_encode(v, arrays, f"{where}[{i}]") for i, v in enumerate(x)]
    if isinstance(x, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in x):
            return {k: _encode(v, arrays, f"{where}[{k!r}]") for k, v in x.items()}
        return {"__items__": [[_encode(k, arrays, where), _encode(v, arrays, f"{where}[{k!r}]")]
                              for k, v in x.items()]}
    raise TypeError(f"{where} is a {type(x).__name__}; cached results hold plain values, lists, dicts and arrays")


def _decode(x: Any, arrays: Mapping[str, np.ndarray]) -> Any:
    if isinstance(x, list):
        return [_decode(v, arrays) for v in x]
    if isinstance(x, dict):
        if "__array__" in x:
            return arrays[x["__array__"]]
        if "__tuple__" in x:
            return tuple(_decode(v, arrays) for v in x["__tuple__"])
        if "__items__" in x:
            return {_hashable(_decode(k, arrays)): _decode(v, arrays) for k, v in x["__items__"]}
        return {k: _decode(v, arrays) for k, v in x.items()}
    return x


def _hashable(k: Any) -> Any:
    return tuple(_hashable(v) for v in k) if isinstance(k, list) else k


class CellCache:
    """Finished cells of sweeps in one folder (see the module docstring).

    Args:
        root: cache folder (created if missing).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if self.root.exists() and not self.root.is_dir():
            raise InvalidInputError(f"sweep cache_dir {self.root} is a file, not a folder")
        self.root.mkdir(parents=True, exist_ok=True)

    def lookup(self, key: str, fn: Callable[..., Any]) -> tuple[bool, Any]:
        """``(True, result)`` for a usable stored entry of ``key``, else ``(False, None)``."""
        meta_path = self.root / f"{key}.json"
        if not meta_path.is_file():
            return False, None
        try:
            meta = json.loads(meta_path.read_text())
            if meta.get("key") != key or meta.get("fn") != _fn_name(fn):
                raise ValueError(f"it records key {meta.get('key')!r} of {meta.get('fn')!r}")
            arrays: dict[str, np.ndarray] = {}
            if meta.get("arrays_sha256") is not None:
                raw = (self.root / f"{key}.safetensors").read_bytes()
                if hashlib.sha256(raw).hexdigest() != meta["arrays_sha256"]:
                    raise ValueError(f"{key}.safetensors does not match its sha256")
                arrays = load_arrays(raw)
            return True, _decode(meta["result"], arrays)
        except (OSError, ValueError, KeyError, TypeError, AttributeError, SafetensorError) as e:
            warnings.warn(f"sweep cache entry {meta_path} is unusable ({e}); recomputing that cell", stacklevel=3)
            return False, None

    def put(self, key: str, fn: Callable[..., Any], result: Any) -> bool:
        """Store ``result`` durably; returns False (with a warning) if it holds a type the cache cannot keep."""
        arrays: dict[str, np.ndarray] = {}
        try:
            encoded = _encode(result, arrays, "result")
        except TypeError as e:
            warnings.warn(f"sweep cache: not storing cell {key}: {e}", stacklevel=3)
            return False
        sha = None
        if arrays:
            blob = save_arrays(arrays)
            sha = hashlib.sha256(blob).hexdigest()
            write_atomic(self.root / f"{key}.safetensors", blob)
        meta = {"key": key, "fn": _fn_name(fn), "arrays_sha256": sha, "result": encoded}
        write_atomic(self.root / f"{key}.json", json.dumps(meta))
        return True

    def keys(self) -> list[str]:
        """Keys with a committed entry (not checked)."""
        return sorted(p.stem for p in self.root.glob("*.json"))
