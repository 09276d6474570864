"""Sweep resume: finished cells are stored as they complete; a killed sweep recomputes only the rest."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from skillweave.sweep import SweepBackend, run_cells
from skillweave.sweep_cache import CellCache, cell_key

SRC = str(Path(__file__).resolve().parents[1] / "src")
SERIAL = SweepBackend(workers=1, progress=False)


@dataclasses.dataclass(frozen=True)
class _Cfg:
    scale: float = 1.0
    grid: tuple[float, ...] = (0.0, 0.5)


def logged_cell(i: int, log: str, cfg: _Cfg) -> dict:
    """Appends ``i`` to ``log`` (one line per computation) and returns mixed values."""
    with open(log, "a") as f:
        f.write(f"{i}\n")
    return {
        "i": i,
        "curve": np.arange(i + 1, dtype=np.float32) * cfg.scale,
        "pair": (i, float("nan") if i == 2 else i / 2),
        "by_seed": {i: [True, None, "x"]},
        "n": np.int64(i),
    }


def _computed(log: Path) -> list[int]:
    return [int(x) for x in log.read_text().split()] if log.exists() else []


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def test_cached_results_come_back_equal_and_are_not_recomputed(tmp_path):
    log = tmp_path / "log"
    cells = [{"i": i, "log": str(log), "cfg": _Cfg()} for i in range(4)]
    first = run_cells(logged_cell, cells, SERIAL, cache_dir=tmp_path / "cache")
    again = run_cells(logged_cell, cells, SERIAL, cache_dir=tmp_path / "cache")
    assert _computed(log) == [0, 1, 2, 3]  # the second sweep computed nothing
    assert all(_same(a, b) for a, b in zip(first, again))
    assert isinstance(again[0]["pair"], tuple) and list(again[1]["by_seed"]) == [1]
    # a changed argument is a different cell
    run_cells(logged_cell, [{**cells[0], "cfg": _Cfg(scale=2.0)}], SERIAL, cache_dir=tmp_path / "cache")
    assert _computed(log) == [0, 1, 2, 3, 0]


def test_process_pool_stores_cells_too(tmp_path):
    log = tmp_path / "log"
    cells = [{"i": i, "log": str(log), "cfg": _Cfg()} for i in range(4)]
    pooled = run_cells(logged_cell, cells, SweepBackend(workers=2, progress=False), cache_dir=tmp_path / "c")
    assert sorted(_computed(log)) == [0, 1, 2, 3]
    assert all(_same(a, b) for a, b in zip(pooled, run_cells(logged_cell, cells, SERIAL, cache_dir=tmp_path / "c")))
    assert len(_computed(log)) == 4


def test_key_is_stable_and_specific():
    a = {"i": 1, "log": "x", "cfg": _Cfg()}
    b = {"cfg": _Cfg(), "log": "x", "i": 1}
    assert cell_key(logged_cell, a) == cell_key(logged_cell, b)
    assert cell_key(logged_cell, a) != cell_key(logged_cell, {**a, "cfg": _Cfg(grid=(0.0, 0.25))})
    assert cell_key(logged_cell, a) != cell_key(_computed, a)
    assert cell_key(logged_cell, {"x": np.zeros(3)}) != cell_key(logged_cell, {"x": np.zeros(3, np.float32)})
    with pytest.raises(TypeError, match="cell argument rng is a Generator"):
        cell_key(logged_cell, {"rng": np.random.default_rng(0)})


@pytest.mark.parametrize("damage", ["torn json", "garbage json", "flipped array byte", "missing arrays"])
def test_corrupt_entries_are_recomputed(tmp_path, damage):
    log, cache = tmp_path / "log", tmp_path / "cache"
    cells = [{"i": i, "log": str(log), "cfg": _Cfg()} for i in range(3)]
    want = run_cells(logged_cell, cells, SERIAL, cache_dir=cache)
    key = cell_key(logged_cell, cells[1])
    meta, arrays = cache / f"{key}.json", cache / f"{key}.safetensors"
    if damage == "torn json":
        meta.write_bytes(meta.read_bytes()[:25])
    elif damage == "garbage json":
        meta.write_text(json.dumps({"key": "other", "fn": "x", "result": 1}))
    elif damage == "flipped array byte":
        data = bytearray(arrays.read_bytes())
        data[-1] ^= 0x01
        arrays.write_bytes(bytes(data))
    else:
        arrays.unlink()
    with pytest.warns(UserWarning, match="unusable"):
        got = run_cells(logged_cell, cells, SERIAL, cache_dir=cache)
    assert _computed(log) == [0, 1, 2, 1]  # only the damaged cell ran again
    assert all(_same(a, b) for a, b in zip(want, got))
    assert CellCache(cache).lookup(key, logged_cell)[0]  # and its entry is whole again


def test_uncacheable_result_is_returned_with_a_warning(tmp_path):
    with pytest.warns(UserWarning, match="not storing cell"):
        out = run_cells(_object_cell, [{"i": 0}], SERIAL, cache_dir=tmp_path)
    assert out[0].i == 0 and CellCache(tmp_path).keys() == []


@dataclasses.dataclass
class _Obj:
    i: int


def _object_cell(i: int) -> _Obj:
    return _Obj(i)


_SWEEP = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from skillweave.sweep import SweepBackend, run_cells

    def slow_cell(i, log):
        with open(log, "a") as f:
            f.write(f"{i}\\n")
        time.sleep(0.08)
        return {"i": i, "sq": np.arange(i) ** 2}

    cache, log = sys.argv[1], sys.argv[2]
    out = run_cells(slow_cell, [{"i": i, "log": log} for i in range(12)], SweepBackend(workers=1, progress=False),
                    cache_dir=cache)
    print(json.dumps([[r["i"], r["sq"].tolist()] for r in out]))
    """
)


def test_killed_sweep_resumes_with_only_the_missing_cells(tmp_path):
    cache, log = tmp_path / "cache", tmp_path / "log"
    env = {**os.environ, "PYTHONPATH": SRC, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-c", _SWEEP, str(cache), str(log)]
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while len(_computed(log)) < 5 and time.monotonic() < deadline:
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.communicate()
    first = _computed(log)
    stored = CellCache(cache).keys()
    assert 4 <= len(stored) < 12  # killed mid-sweep, with finished cells on disk
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60, check=True).stdout
    resumed = _computed(log)[len(first):]
    assert len(resumed) == 12 - len(stored) and set(resumed).isdisjoint(first[: len(stored)])
    assert json.loads(out) == [[i, [k * k for k in range(i)]] for i in range(12)]
