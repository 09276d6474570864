"""Results I/O: every ``reproduce NAME`` writes ``NAME.json`` (+ PNGs) with config, seeds, machine."""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from skillweave.core.files import write_atomic
from skillweave.core.validation import InvalidInputError


def machine_info() -> dict[str, Any]:
    """A short description of the machine a result was produced on."""
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["torch_threads"] = torch.get_num_threads()
    except ImportError:
        pass
    try:
        with open("/proc/meminfo") as f:
            info["mem_gib"] = round(int(f.readline().split()[1]) / 2**20, 1)
    except OSError:
        pass
    info.update(_cpu_model())
    return info


def _cpu_model() -> dict[str, Any]:
    """The CPU's model name and widest vector extension (kernels chosen by torch and OpenBLAS differ with
    it, and so can float results and speed)."""
    try:
        with open("/proc/cpuinfo") as f:
            lines = f.read().splitlines()
    except OSError:
        return {}
    fields: dict[str, str] = {}
    for line in lines:  # one block per core: the first one's values
        key, sep, value = line.partition(":")
        if sep and key.strip() in ("model name", "flags"):
            fields.setdefault(key.strip(), value.strip())
    flags = set(fields.get("flags", "").split())
    simd = next((x for x in ("avx512f", "avx2", "avx", "sse4_2") if x in flags), None)
    return {k: v for k, v in (("cpu_model", fields.get("model name")), ("simd", simd)) if v}


def to_jsonable(x: Any) -> Any:
    """Convert dataclasses, NumPy scalars/arrays, Paths and tuples into JSON-able values."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {k: to_jsonable(v) for k, v in dataclasses.asdict(x).items()}
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None if np.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, Path):
        return str(x)
    return x


def write_results(out_dir: str | Path, name: str, results: dict[str, Any], **meta: Any) -> Path:
    """Write ``out_dir/name.json`` holding ``results`` plus ``meta`` (config, seeds, durations) and machine."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "name": name,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": machine_info(),
        **{k: to_jsonable(v) for k, v in meta.items()},
        **to_jsonable(results),
    }
    path = out / f"{name}.json"
    return write_atomic(path, json.dumps(doc, indent=2))  # a crash never leaves a half-written results file


def read_results(path: str | Path) -> dict[str, Any]:
    """Load a results JSON written by :func:`write_results`."""
    return json.loads(Path(path).read_text())


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a success rate (Wilson 1927); (nan, nan) for n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    den = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    # the interval holds the observed rate; at 0/n and n/n float rounding would put it a hair outside
    return float(min(p, max(0.0, centre - half))), float(max(p, min(1.0, centre + half)))


def seed_ranges(*ranges: tuple[int, int]) -> tuple[int, ...]:
    """The seeds ``start, start + 1, …, stop − 1`` of each ``(start, stop)`` pair, in order."""
    return tuple(s for start, stop in ranges for s in range(start, stop))


@dataclasses.dataclass(frozen=True)
class SeedSplit:
    """Design seeds (anything may be chosen on them) and evaluation seeds (never used for a choice).

    Issue 17's evaluation protocol: every reproduction declares both, they are disjoint (checked here), and
    the reported numbers come from the evaluation seeds only. ``note`` says what a seed is where that is not
    a plain environment seed (e.g. a (data seed, start seed) pair); ``roles`` optionally names the evaluation
    seeds of each part of a reproduction.
    """

    design: tuple[int, ...]
    evaluation: tuple[int, ...]
    note: str = ""
    roles: dict[str, list[int]] | None = None

    def __post_init__(self) -> None:
        if not self.evaluation:
            raise InvalidInputError("seeds.evaluation is empty: a reproduction must evaluate on some seed")
        shared = sorted(set(self.design) & set(self.evaluation))
        if shared:
            more = f" (and {len(shared) - 5} more)" if len(shared) > 5 else ""
            raise InvalidInputError(
                f"seeds.design and seeds.evaluation overlap in {shared[:5]}{more}: evaluation seeds must never "
                "have been used for a choice (issue 17); pick another evaluation offset or fewer seeds"
            )

    def to_json(self) -> dict[str, Any]:
        """``{"design": [...], "evaluation": [...], "note": ..., "roles": ...}`` for ``NAME.json``."""
        doc: dict[str, Any] = {"design": sorted(set(self.design)), "evaluation": sorted(set(self.evaluation))}
        if self.note:
            doc["note"] = self.note
        if self.roles:
            doc["roles"] = {k: list(v) for k, v in self.roles.items()}
        return doc


def rate_with_interval(successes: int | float, n: int, key: str = "success_rate") -> dict[str, Any]:
    """``{key: successes / n, key + "_wilson95": [lo, hi]}``, the 95% Wilson interval (both None for n = 0)."""
    s = int(np.rint(successes))
    lo, hi = wilson_interval(s, n)
    return {key: s / n if n > 0 else None, f"{key}_wilson95": [lo, hi] if n > 0 else None}


def quartiles(values: Any, axis: int = 0) -> dict[str, Any]:
    """``{"q1", "median", "q3"}`` of ``values`` along ``axis`` (over randomisations), as lists or floats."""
    a = np.asarray(values, dtype=float)
    q = np.quantile(a, [0.25, 0.5, 0.75], axis=axis)
    return {"q1": q[0].tolist(), "median": q[1].tolist(), "q3": q[2].tolist()}
