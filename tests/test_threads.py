"""``fix_threads`` reaches NumPy's BLAS and torch, and sweep workers forked from a parent whose OpenBLAS has
already started its threads run with one."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from skillweave.core.threads import blas_libraries, fix_threads
from skillweave.sweep import SweepBackend, run_cells

pytestmark = pytest.mark.skipif(not blas_libraries(), reason="threadpoolctl finds no BLAS library here")


def _counts(x: int) -> tuple[int, list[int], int]:
    np.ones((64, 64)) @ np.ones((64, 64))  # BLAS in use in the worker
    return x, [lib.get_num_threads() for lib in blas_libraries()], torch.get_num_threads()


def test_fix_threads_sets_blas_and_torch_and_rejects_zero():
    before = ([lib.get_num_threads() for lib in blas_libraries()], torch.get_num_threads())
    try:
        for lib in blas_libraries():
            lib.set_num_threads(2)
        fix_threads(1)
        assert _counts(0)[1:] == ([1] * len(blas_libraries()), 1)
        with pytest.raises(ValueError, match="n >= 1"):
            fix_threads(0)
    finally:
        for lib, n in zip(blas_libraries(), before[0]):
            lib.set_num_threads(n)
        torch.set_num_threads(before[1])


def test_pool_workers_run_one_blas_thread_even_if_the_parent_started_more():
    before = [lib.get_num_threads() for lib in blas_libraries()]
    try:
        for lib in blas_libraries():
            lib.set_num_threads(2)
        np.ones((256, 256)) @ np.ones((256, 256))  # the parent's threads exist before the fork
        out = run_cells(_counts, [{"x": i} for i in range(4)], SweepBackend(workers=2, progress=False))
    finally:
        for lib, n in zip(blas_libraries(), before):
            lib.set_num_threads(n)
    assert [o[0] for o in out] == [0, 1, 2, 3]
    assert all(o[1] == [1] * len(blas_libraries()) and o[2] == 1 for o in out)
