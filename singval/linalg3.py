"""numba pieces for stacks of 3×3 matrices, shared by the ADMM's kernels and the rotations.

numpy and (optionally) numba only, below every other singval module: a cyclic Jacobi eigen-solver of a
symmetric 3×3 matrix, the chunking of a parallel loop, :func:`compile_pair` (parallel and serial variants with
separate caches), and :func:`rotations3`, the det-corrected polar rotation of every matrix of a large stack.
"""

from __future__ import annotations

import os
import time
import types
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

try:
    import numba as nb
except ImportError:  # pragma: no cover - numba is a dependency; this keeps a broken install usable
    nb = None  # type: ignore[assignment]

Array = NDArray[np.float64]

__all__ = ["AVAILABLE", "PARALLEL_IDLE_MIN_ELEMENTS", "PARALLEL_MIN_ELEMENTS", "compile_pair", "rotations3",
           "machine_busy", "use_parallel"]

#: From this many elements the parallel kernels are always used.
PARALLEL_MIN_ELEMENTS = 20_000

#: From this many elements the parallel kernels are used while the other processes leave a core to spare
#: (:func:`machine_busy`). Measured on the twisted bar (``scale.py``'s problem, bcd(3)): on a quiet machine 8k
#: tets 3.8 → 2.4 s and 2k 1.43 → 0.97 s with the same iterates; with both cores taken by two other processes
#: the parallel kernels made the 8k run 6.0 → 8.5 s, as each parallel region waits for a core.
PARALLEL_IDLE_MIN_ELEMENTS = 2_000

#: Seconds between two readings of the machine's CPU time.
LOAD_READ_EVERY = 1.0

#: Other processes using more than this many cores make the machine busy.
BUSY_CORES = 0.5


class _CpuReading:
    """The machine's busy CPU seconds (``/proc/stat``) less this process's own, between two readings."""

    def __init__(self) -> None:
        self.at: float | None = None
        self.machine = 0.0
        self.own = 0.0
        self.busy = False

    @staticmethod
    def _machine_seconds() -> float | None:
        try:
            with open("/proc/stat", encoding="ascii") as f:
                ticks = [int(v) for v in f.readline().split()[1:]]
        except (OSError, ValueError):
            return None
        idle = ticks[3] + (ticks[4] if len(ticks) > 4 else 0)  # idle + iowait
        return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")

    def update(self) -> bool:
        now = time.monotonic()
        if self.at is not None and now - self.at < LOAD_READ_EVERY:
            return self.busy
        machine, own = self._machine_seconds(), time.process_time()
        if machine is None:  # not Linux: the load average, of which this process may be one
            try:
                self.busy = os.getloadavg()[0] > (os.cpu_count() or 1) + BUSY_CORES  # this process's ~1 besides
            except (AttributeError, OSError):  # no load average (Windows): take the machine as idle
                self.busy = False
        elif self.at is not None:
            others = ((machine - self.machine) - (own - self.own)) / (now - self.at)
            self.busy = others > BUSY_CORES
        self.at, self.machine, self.own = now, machine or 0.0, own
        return self.busy


_cpu = _CpuReading()
_cpu.update()  # the first reading at import, so the first kernels (after the problem's build) have a verdict


def machine_busy() -> bool:
    """Whether other processes used more than :data:`BUSY_CORES` cores since the last reading (≥ 1 s ago).

    Returns
    -------
    bool
        False until a second reading exists (the first is taken at import).
    """
    return _cpu.update()


def use_parallel(m: int) -> bool:
    """Whether a kernel over ``m`` elements should take its parallel variant (the results are the same).

    Parameters
    ----------
    m : int
        Number of elements.

    Returns
    -------
    bool
        True from :data:`PARALLEL_MIN_ELEMENTS`; from :data:`PARALLEL_IDLE_MIN_ELEMENTS` while the machine is
        not busy (:func:`machine_busy`); else False.
    """
    if m >= PARALLEL_MIN_ELEMENTS:
        return True
    return m >= PARALLEL_IDLE_MIN_ELEMENTS and not machine_busy()


AVAILABLE = nb is not None

F = TypeVar("F", bound=Callable[..., Any])


def _renamed(fn: F, suffix: str) -> F:
    """A copy of the function ``fn`` whose name and qualified name end in ``suffix``."""
    g = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__, fn.__closure__)
    g.__qualname__ = fn.__qualname__ + suffix
    g.__doc__, g.__module__ = fn.__doc__, fn.__module__
    return cast(F, g)


def compile_pair(body: F) -> tuple[F, F]:
    """``(parallel, serial)`` compiled variants of the kernel ``body``, each with its own on-disk cache.

    numba's cache is named after the function's qualified name and keyed by the signature, not by the
    ``parallel`` flag: two ``njit(cache=True)`` wrappers of one function share one cache entry, so whichever
    variant compiled first was loaded for both. The serial one usually came first (small problems, the tests),
    and from then on every "parallel" kernel ran on one core (seen: the σmax kernel at 972,000 elements,
    1.0 CPU-second per wall-second in both). Each variant here compiles a renamed copy of ``body``.
    """
    par = nb.njit(cache=True, parallel=True)(_renamed(body, "_par"))
    ser = nb.njit(cache=True, parallel=False)(_renamed(body, "_ser"))
    return cast(F, par), cast(F, ser)



if AVAILABLE:

    @nb.njit(cache=True, inline="always")
    def _jacobi3(a: Array, v: Array) -> None:
        """Diagonalise the symmetric 3×3 ``a`` in place; eigenvectors into the columns of ``v``."""
        for i in range(3):
            for j in range(3):
                v[i, j] = 1.0 if i == j else 0.0
        for _ in range(16):
            off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
            scale = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
            if off <= 1e-32 * scale or off == 0.0:
                return
            for p in range(2):
                for q in range(p + 1, 3):
                    apq = a[p, q]
                    if apq == 0.0:
                        continue
                    theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                    t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                    c = 1.0 / np.sqrt(t * t + 1.0)
                    s = t * c
                    for k in range(3):
                        akp = a[k, p]
                        akq = a[k, q]
                        a[k, p] = c * akp - s * akq
                        a[k, q] = s * akp + c * akq
                    for k in range(3):
                        apk = a[p, k]
                        aqk = a[q, k]
                        a[p, k] = c * apk - s * aqk
                        a[q, k] = s * apk + c * aqk
                    for k in range(3):
                        vkp = v[k, p]
                        vkq = v[k, q]
                        v[k, p] = c * vkp - s * vkq
                        v[k, q] = s * vkp + c * vkq

    @nb.njit(cache=True, inline="always")
    def _order3_desc(l0: float, l1: float, l2: float, out: NDArray[np.int64]) -> None:
        """Indices of (l0, l1, l2) in descending order into ``out`` (no allocation)."""
        i0, i1, i2 = 0, 1, 2
        v0, v1, v2 = l0, l1, l2
        if v0 < v1:
            i0, i1 = i1, i0
            v0, v1 = v1, v0
        if v1 < v2:
            i1, i2 = i2, i1
            v1, v2 = v2, v1
        if v0 < v1:
            i0, i1 = i1, i0
            v0, v1 = v1, v0
        out[0] = i0
        out[1] = i1
        out[2] = i2

    @nb.njit(cache=True, inline="always")
    def _chunk(ch: int, m: int, nchunks: int) -> tuple[int, int]:
        """Elements ``lo:hi`` of chunk ``ch`` when ``m`` elements are cut into ``nchunks`` (the prange unit)."""
        return ch * m // nchunks, (ch + 1) * m // nchunks

    @nb.njit(cache=True, inline="always")
    def _tmul_pair(R: Array, i: int, Y: Array, j: int, out: Array) -> None:
        """``out = R[i]ᵀ Y[j]`` for stacks (., 3, 3), into ``out`` (3, 3)."""
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for c in range(3):
                    acc += R[i, c, a] * Y[j, c, b]
                out[a, b] = acc

    @nb.njit(cache=True, inline="always")
    def _mul_pair(R: Array, i: int, M: Array, Z: Array, j: int) -> None:
        """``Z[j] = R[i] M`` for stacks (., 3, 3) and ``M`` (3, 3)."""
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for c in range(3):
                    acc += R[i, a, c] * M[c, b]
                Z[j, a, b] = acc

    @nb.njit(cache=True, inline="always")
    def _right_vectors(A: Array, j: int, g: Array, v: Array, order: NDArray[np.int64], V: Array) -> None:
        """``V`` (3, 3): the eigenvectors of ``A[j]ᵀ A[j]`` by descending eigenvalue, ``det V = +1``."""
        _tmul_pair(A, j, A, j, g)
        _jacobi3(g, v)
        _order3_desc(g[0, 0], g[1, 1], g[2, 2], order)
        for i in range(3):
            for p in range(3):
                V[p, i] = v[p, order[i]]
        detv = (V[0, 0] * (V[1, 1] * V[2, 2] - V[1, 2] * V[2, 1]) - V[0, 1] * (V[1, 0] * V[2, 2] - V[1, 2] * V[2, 0])
                + V[0, 2] * (V[1, 0] * V[2, 1] - V[1, 1] * V[2, 0]))
        if detv < 0.0:
            for p in range(3):
                V[p, 2] = -V[p, 2]

    @nb.njit(cache=True, inline="always")
    def _left_vectors(A: Array, j: int, V: Array, min_ratio: float, U: Array) -> bool:
        """``U`` (3, 3): ``A[j] v1, A[j] v2`` orthonormalised (Gram-Schmidt, twice), ``u3 = u1 × u2``; False when
        ``|A v2| <= min_ratio |A v1|`` (the eigenvectors of ``AᵀA`` do not decide the rotation then)."""
        for i in range(2):
            for p in range(3):
                U[p, i] = A[j, p, 0] * V[0, i] + A[j, p, 1] * V[1, i] + A[j, p, 2] * V[2, i]
        n1 = np.sqrt(U[0, 0] ** 2 + U[1, 0] ** 2 + U[2, 0] ** 2)
        if not n1 > 0.0:
            return False
        for p in range(3):
            U[p, 0] /= n1
        for _ in range(2):
            dot = U[0, 0] * U[0, 1] + U[1, 0] * U[1, 1] + U[2, 0] * U[2, 1]
            for p in range(3):
                U[p, 1] -= dot * U[p, 0]
        n2 = np.sqrt(U[0, 1] ** 2 + U[1, 1] ** 2 + U[2, 1] ** 2)
        if not n2 > min_ratio * n1:
            return False
        for p in range(3):
            U[p, 1] /= n2
        U[0, 2] = U[1, 0] * U[2, 1] - U[2, 0] * U[1, 1]
        U[1, 2] = U[2, 0] * U[0, 1] - U[0, 0] * U[2, 1]
        U[2, 2] = U[0, 0] * U[1, 1] - U[1, 0] * U[0, 1]
        return True

    @nb.njit(cache=True, parallel=True)
    def _rotations3(A: Array, min_ratio: float) -> tuple[Array, NDArray[np.bool_]]:  # pragma: no cover - compiled
        m = A.shape[0]
        R = np.empty_like(A)
        ok = np.ones(m, dtype=np.bool_)
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo, hi = _chunk(ch, m, nchunks)
            g = np.empty((3, 3))
            v = np.empty((3, 3))
            V = np.empty((3, 3))
            U = np.empty((3, 3))
            order = np.empty(3, dtype=np.int64)
            for j in range(lo, hi):
                _right_vectors(A, j, g, v, order, V)
                if not _left_vectors(A, j, V, min_ratio, U):
                    ok[j] = False
                    continue
                for p in range(3):
                    for q in range(3):
                        R[j, p, q] = U[p, 0] * V[q, 0] + U[p, 1] * V[q, 1] + U[p, 2] * V[q, 2]
        return R, ok


#: below this σ2/σ1 an element's rotation is taken from numpy's SVD (the eigenvectors of AᵀA lose accuracy as
#: (σ1/σ2)²; at 1e-4 the rotation is still within ~1e-8 of numpy's)
MIN_SIGMA_RATIO = 1e-4


def rotations3(A: Array) -> Array | None:
    """The det-corrected polar rotations ``U diag(1, 1, det UVᵀ) Vᵀ`` of a stack ``A`` (m, 3, 3), or None.

    From the Jacobi eigenvectors ``V`` of ``AᵀA`` (det made +1), ``u1, u2`` the orthonormalised ``A v1, A v2`` and
    ``u3 = u1 × u2``, in parallel; elements with ``σ2 < MIN_SIGMA_RATIO σ1`` (or zero) are redone with numpy's SVD.
    Equal to numpy's to about ``1e-13`` for ``σ1/σ2`` up to ~10³ (tested).

    Parameters
    ----------
    A : ndarray, shape (m, 3, 3)

    Returns
    -------
    ndarray, shape (m, 3, 3), or None
        None when numba is missing or the stack is small (below :data:`PARALLEL_MIN_ELEMENTS`): use numpy.
    """
    if not AVAILABLE or A.ndim != 3 or A.shape[1:] != (3, 3) or A.shape[0] < PARALLEL_MIN_ELEMENTS:
        return None
    R, ok = _rotations3(np.ascontiguousarray(A, dtype=np.float64), MIN_SIGMA_RATIO)
    bad = np.flatnonzero(~ok)
    if bad.size:
        U, _, Vt = np.linalg.svd(A[bad])
        sign = np.where(np.linalg.det(U @ Vt) < 0, -1.0, 1.0)
        U[..., :, -1] *= sign[..., None]
        R[bad] = U @ Vt
    return np.asarray(R, dtype=np.float64)
