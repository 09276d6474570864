"""A compute process's settings: its threads (torch's, OpenMP's and the BLAS library NumPy calls) and how
the C allocator keeps freed memory.

A fixed count matters twice. How a float reduction is split over threads changes its sum, so results are
the same on every machine only with the same count; and NumPy's OpenBLAS starts one thread per core that
busy-waits (``sched_yield``) after every call, which in a process that mixes small NumPy products with
MuJoCo and torch work (the gear assembly's skills, its rollout collection) cost 30–50 % of the process's CPU
as system time and slowed the worker beside it (docs/performance.md).

Training a CNN frees and re-allocates the same large activation buffers every step; glibc hands blocks above
its mmap threshold back to the kernel at once, so every step faults the pages in again (the gear assembly's
CNN training: a third of its CPU in the kernel). :func:`keep_freed_memory` keeps them in the heap.
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys
from typing import Any

_BLAS: list[Any] | None = None


def blas_libraries() -> list[Any]:
    """threadpoolctl's controllers of the BLAS libraries loaded (NumPy's OpenBLAS), found once: listing them
    scans every loaded shared library (~2 ms); a get/set of their thread count afterwards is ~1 µs."""
    global _BLAS
    if _BLAS is None:
        from threadpoolctl import ThreadpoolController

        _BLAS = [lib for lib in ThreadpoolController().lib_controllers if lib.user_api == "blas"]
    return _BLAS


def fix_threads(n: int) -> None:
    """Use ``n`` threads for the rest of the process: OpenMP (for libraries not started yet), the loaded BLAS
    libraries and torch (imported if it is not yet, skipped if it is not installed)."""
    if n < 1:
        raise ValueError(f"fix_threads needs n >= 1, got {n}")
    os.environ["OMP_NUM_THREADS"] = str(n)
    for lib in blas_libraries():
        lib.set_num_threads(n)
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(n)


_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4  # glibc's mallopt parameters (malloc.h)


@functools.cache
def keep_freed_memory() -> bool:
    """Let glibc's allocator keep freed memory for reuse instead of returning it to the kernel: no mmap'd
    blocks, no trimming of the heap (the process's resident size stays at its peak). Changes no result, only
    where blocks live. Returns whether it applied (``False`` without glibc's ``mallopt``, e.g. on macOS); a
    process applies it once, later calls return the first answer."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own symbols: the C library it runs on
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, 2**31 - 1))
