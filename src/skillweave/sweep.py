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
from typing import Any

from tqdm.auto import tqdm

from skillweave.core.optional import require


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


def run_cells(
    fn: Callable[..., Any],
    cells: Sequence[dict[str, Any]],
    backend: SweepBackend | None = None,
    desc: str = "sweep",
) -> list[Any]:
    """Run ``fn(**cell)`` for every cell and return the results in cell order."""
    backend = backend or SweepBackend()
    if not cells:
        return []
    if backend.kind == "ray":
        return _run_ray(fn, cells, backend, desc)
    workers = backend.workers or os.cpu_count() or 1
    workers = min(workers, len(cells))
    bar = tqdm(total=len(cells), desc=desc, disable=not backend.progress, leave=False)
    try:
        if workers <= 1:
            out = []
            for c in cells:
                out.append(fn(**c))
                bar.update()
            return out
        results: list[Any] = [None] * len(cells)
        with ProcessPoolExecutor(max_workers=workers, initializer=_limit_threads) as pool:
            futures = {pool.submit(fn, **c): i for i, c in enumerate(cells)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update()
        return results
    finally:
        bar.close()


def _limit_threads() -> None:
    # One BLAS/torch thread per worker process: the pool already uses every core.
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


def _run_ray(fn: Callable[..., Any], cells: Sequence[dict[str, Any]], backend: SweepBackend, desc: str) -> list:
    ray = require("ray", "ray", "Sweeps on the Ray backend")

    if not ray.is_initialized():
        address = backend.address or os.environ.get("RAY_ADDRESS")
        kwargs: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False}
        if address:
            kwargs["address"] = address
        else:
            kwargs.update(num_cpus=backend.workers or os.cpu_count(), include_dashboard=False)
        ray.init(**kwargs)

    def _call(cell: dict[str, Any]) -> Any:
        _limit_threads()
        return fn(**cell)

    remote = ray.remote(_call)
    refs = [remote.remote(c) for c in cells]
    index = {r: i for i, r in enumerate(refs)}
    results: list[Any] = [None] * len(cells)
    pending = list(refs)
    with tqdm(total=len(cells), desc=f"{desc} (ray)", disable=not backend.progress, leave=False) as bar:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for r in done:
                results[index[r]] = ray.get(r)
                bar.update()
    return results
