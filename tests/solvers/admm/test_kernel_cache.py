"""The parallel kernels stay parallel when their serial twin was compiled (and cached) first.

numba names its on-disk cache after the function and keys it by signature, not by ``parallel``: two
``njit(cache=True)`` wrappers of one function shared an entry, and the first variant compiled was loaded for
both. After the tests (small problems: the serial kernels) every "parallel" kernel ran on one core.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from singval.solvers.admm import fused, kernels, phase1_kernels

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed")

PAIRS = [(kernels._sigma_max_par, kernels._sigma_max_ser), (kernels._anchored_min_par, kernels._anchored_min_ser),
         (phase1_kernels._prox_par, phase1_kernels._prox_ser), (fused._fused_par, fused._fused_ser)]

SERIAL_FIRST = """
import numpy as np
from singval.solvers.admm import kernels
kernels._sigma_max_ser(np.random.rand(50, 3, 3), np.full(50, 0.1), False)
"""

PARALLEL_THEN = """
import numba, numpy as np
from singval.solvers.admm import kernels
kernels._sigma_max_par(np.random.rand(50, 3, 3), np.full(50, 0.1), False)
print(numba.threading_layer())  # raises ValueError when no parallel region ever started its threads
"""


def test_each_variant_has_its_own_cache_name():
    names = [f.py_func.__qualname__ for pair in PAIRS for f in pair]
    assert len(set(names)) == len(names)
    for par, ser in PAIRS:
        assert par.targetoptions.get("parallel") is True and not ser.targetoptions.get("parallel")


def test_the_parallel_kernel_runs_parallel_after_the_serial_one_was_cached(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), NUMBA_NUM_THREADS="2")
    for code in (SERIAL_FIRST, PARALLEL_THEN):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
    assert any(tmp_path.joinpath("cache").rglob("*_ser-*.nbi"))  # the serial variant was cached first
    assert out.stdout.strip() in {"omp", "tbb", "workqueue"}


@pytest.mark.parametrize(("machine_s", "idle"), [(2.0, True), (4.0, False)])
def test_mid_sizes_go_parallel_only_while_other_processes_leave_a_core(monkeypatch, machine_s, idle):
    """Over 2 s this process used 2 CPU-seconds; the machine 2 (only ours: idle) or 4 (another core busy)."""
    from singval import linalg3

    clock = iter([10.0, 12.0])
    own = iter([5.0, 7.0])
    machine = iter([100.0, 100.0 + machine_s])
    monkeypatch.setattr(linalg3, "_cpu", linalg3._CpuReading())
    monkeypatch.setattr(linalg3.time, "monotonic", lambda: next(clock))
    monkeypatch.setattr(linalg3.time, "process_time", lambda: next(own))
    monkeypatch.setattr(linalg3._CpuReading, "_machine_seconds", staticmethod(lambda: next(machine)))
    assert linalg3.use_parallel(linalg3.PARALLEL_IDLE_MIN_ELEMENTS)  # first reading: not busy yet
    assert linalg3.use_parallel(linalg3.PARALLEL_IDLE_MIN_ELEMENTS) is idle  # the second decides
    assert linalg3.use_parallel(linalg3.PARALLEL_MIN_ELEMENTS)  # large: always, without a reading
    assert not linalg3.use_parallel(linalg3.PARALLEL_IDLE_MIN_ELEMENTS - 1)  # small: never


def test_the_machine_reading_is_real():
    from singval import linalg3

    seconds = linalg3._CpuReading._machine_seconds()
    assert seconds is None or seconds > 0.0
