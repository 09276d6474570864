"""``fix_threads`` reaches NumPy's BLAS and torch, and sweep workers forked from a parent whose OpenBLAS has
already started its threads run with one."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from skillweave.core.process import blas_libraries, fix_threads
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


_CHURN = """
import resource, sys
import os
import subprocess
import sys

import numpy as np
from skillweave.core.process import keep_freed_memory
applied = keep_freed_memory() if sys.argv[1] == "keep" else None
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    a = np.ones(8_000_000)  # 64 MB: above glibc's mmap threshold
    del a
print(applied, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_freed_memory_stops_faulting_the_same_buffer_in_again():
    def faults(mode: str) -> tuple[str, int]:
        out = subprocess.run([sys.executable, "-c", _CHURN, mode], capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
        applied, n = out.stdout.split()
        return applied, int(n)

    (_, plain), (applied, kept) = faults("plain"), faults("keep")
    assert applied == "True"
    assert kept * 4 < plain  # the freed buffer is reused from the heap, not mapped and faulted in again
