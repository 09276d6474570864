"""Sweep runner used by every reproduction: independent cells on local processes or Ray tasks.

A *cell* is a picklable dict of arguments for a top-level function; each carries its own seed, so a
cell's result does not depend on where or in which order it runs. Hence identical seeds give
identical results on both backends.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from skillweave.core.optional import require
from skillweave.sweep_cache import CellCache, cell_key

LOOPBACK = "127.0.0.1"


@dataclass(frozen=True)
class SweepBackend:
    """Where cells run.

    Args:
        kind: ``"local"`` (process pool; ``workers=1`` runs in-process) or ``"ray"``.
        workers: local processes (default: CPU count).
        address: Ray cluster address (``None``: ``RAY_ADDRESS`` or a local instance).
        progress: show a progress bar.
    """

    kind: str = "local"
    workers: int | None = None
    address: str | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.kind not in ("local", "ray"):
            raise ValueError(f"unknown sweep backend {self.kind!r}; use 'local' or 'ray'")


def chunks(xs: Sequence[Any], n: int) -> list[list[Any]]:
    """``xs`` in at most ``n`` consecutive chunks of equal size (the last may be shorter): seeds per cell."""
    k = max(1, -(-len(xs) // n))
    return [list(xs[i : i + k]) for i in range(0, len(xs), k)]


def run_cells(
    fn: Callable[..., Any],
    cells: Sequence[dict[str, Any]],
    backend: SweepBackend | None = None,
    desc: str = "sweep",
    cache_dir: str | Path | None = None,
) -> list[Any]:
    """Run ``fn(**cell)`` for every cell and return the results in cell order.

    With ``cache_dir`` each cell's result is stored there as soon as it finishes
    (:class:`~skillweave.sweep_cache.CellCache`: JSON + safetensors, keyed by ``fn``'s qualified name and
    the cell's arguments), and cells already stored are not run again, so a sweep killed halfway
    resumes where it stopped. A torn or corrupt entry is recomputed.
    """
    backend = backend or SweepBackend()
    if not cells:
        return []
    results: list[Any] = [None] * len(cells)
    todo = list(range(len(cells)))
    store: Callable[[int, Any], None] = results.__setitem__
    if cache_dir is not None:
        cache = CellCache(cache_dir)
        keys = [cell_key(fn, c) for c in cells]
        todo = []
        for i, k in enumerate(keys):
            hit, value = cache.lookup(k, fn)
            if hit:
                results[i] = value
            else:
                todo.append(i)

        def store(i: int, value: Any) -> None:
            cache.put(keys[i], fn, value)
            results[i] = value

    if todo:
        pending = [(i, cells[i]) for i in todo]
        if backend.kind == "ray":
            _run_ray(fn, pending, backend, desc, store)
        else:
            _run_local(fn, pending, backend, desc, store)
    return results


def _run_local(
    fn: Callable[..., Any],
    cells: list[tuple[int, dict[str, Any]]],
    backend: SweepBackend,
    desc: str,
    store: Callable[[int, Any], None],
) -> None:
    workers = min(backend.workers or os.cpu_count() or 1, len(cells))
    with tqdm(total=len(cells), desc=desc, disable=not backend.progress, leave=False) as bar:
        if workers <= 1:
            for i, c in cells:
                store(i, fn(**c))
                bar.update()
            return
        with ProcessPoolExecutor(max_workers=workers, initializer=_limit_threads) as pool:
            futures = {pool.submit(fn, **c): i for i, c in cells}
            for fut in as_completed(futures):
                store(futures[fut], fut.result())
                bar.update()


def _limit_threads() -> None:
    # One BLAS/torch thread per worker process: the pool already uses every core. A forked worker inherits the
    # parent's running OpenBLAS, so an environment variable alone would not reach it. Freed memory stays in the
    # worker's heap (core.process).
    from skillweave.core.process import fix_threads, keep_freed_memory

    fix_threads(1)
    keep_freed_memory()


def _loopback_ray_init(ray: Any, **kwargs: Any) -> None:
    """Start a local Ray instance whose servers listen on 127.0.0.1 only.

    ``ray.init(_node_ip_address="127.0.0.1")`` alone is not enough on Linux: Ray replaces a loopback
    node address by the machine's routable IP, and its GCS/raylet gRPC servers then listen on every
    interface. With ``ENABLE_RAY_CLUSTER`` off (what ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` sets at
    import) the node address stays 127.0.0.1 and the servers bind to loopback, which is checked below.
    """
    from ray._private import ray_constants

    saved = ray_constants.ENABLE_RAY_CLUSTER
    ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        ctx = ray.init(**kwargs, _node_ip_address=LOOPBACK, include_dashboard=False)
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = saved
    ip = ctx.address_info.get("node_ip_address")
    if ip != LOOPBACK:
        ray.shutdown()
        raise RuntimeError(f"the local Ray instance came up on {ip}, not {LOOPBACK}; refusing to run on it")


def _run_ray(
    fn: Callable[..., Any],
    cells: list[tuple[int, dict[str, Any]]],
    backend: SweepBackend,
    desc: str,
    store: Callable[[int, Any], None],
) -> None:
    ray = require("ray", "ray", "Sweeps on the Ray backend")

    if not ray.is_initialized():
        address = backend.address or os.environ.get("RAY_ADDRESS")
        if address:
            ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
        else:
            _loopback_ray_init(
                ray, num_cpus=backend.workers or os.cpu_count(), ignore_reinit_error=True, log_to_driver=False
            )

    def _call(cell: dict[str, Any]) -> Any:
        _limit_threads()
        return fn(**cell)

    remote = ray.remote(_call)
    index = {remote.remote(c): i for i, c in cells}
    pending = list(index)
    with tqdm(total=len(cells), desc=f"{desc} (ray)", disable=not backend.progress, leave=False) as bar:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                store(index[r], ray.get(r))
                bar.update()
