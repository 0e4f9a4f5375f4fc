"""The ADMM's inner bound check on (m, 3, 3) stacks: singular values and signs without ``np.linalg.svd``.

:func:`singval.solvers.admm.scalars.bound_violation` runs before every stop and every inexact offer.
With numpy it is one LAPACK SVD and one LU per element: measured 3.7 s and 0.37 s for 250,000 random
3×3 matrices (load 10), so ~15 s per check at 972,000 tets, where a check runs twice per inexact solve
(``benchmarks/results/scale_1M.md``). Here the singular values are the square roots of the eigenvalues
of ``AᵀA`` (the kernels' cyclic Jacobi, parallel over elements) and the determinants are the cofactor
expansion, in one pass. The elements that decide the check (the largest ratio, σmax and smallest σmin,
and any determinant near zero) are then recomputed with numpy, so the check gives numpy's answer:
the fast values only choose which elements numpy looks at. The certificate after the solve stays numpy's
(:func:`singval.certify`); this module is not used for it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from singval.memo import singular_values
from singval.solvers.admm import kernels

__all__ = ["MIN_ELEMENTS", "fast_svals_det3", "svals_det"]

Array = NDArray[np.float64]

#: from this many 3×3 elements the numba pass is used (below it numpy's SVD and det, as before)
MIN_ELEMENTS = kernels.PARALLEL_MIN_ELEMENTS

#: elements within this relative distance of an extreme value are recomputed with numpy
EXTREME_RTOL = 1e-6

#: a determinant below this times σmax³ has its sign recomputed with numpy
DET_RTOL = 1e-10

if kernels.AVAILABLE:
    import numba as nb

    from singval.solvers.admm.kernels import _chunk, _jacobi3, _order3_desc, _tmul_into

    @nb.njit(cache=True, parallel=True)
    def _svals_det3(A: Array) -> tuple[Array, Array]:  # pragma: no cover - compiled
        m = A.shape[0]
        s = np.empty((m, 3))
        det = np.empty(m)
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo, hi = _chunk(ch, m, nchunks)
            g = np.empty((3, 3))
            v = np.empty((3, 3))
            order = np.empty(3, dtype=np.int64)
            for j in range(lo, hi):
                _tmul_into(A, A, j, g)  # g = A_jᵀ A_j
                _jacobi3(g, v)
                _order3_desc(g[0, 0], g[1, 1], g[2, 2], order)
                for i in range(3):
                    x = g[order[i], order[i]]
                    s[j, i] = np.sqrt(x) if x > 0.0 else 0.0
                det[j] = (A[j, 0, 0] * (A[j, 1, 1] * A[j, 2, 2] - A[j, 1, 2] * A[j, 2, 1])
                          - A[j, 0, 1] * (A[j, 1, 0] * A[j, 2, 2] - A[j, 1, 2] * A[j, 2, 0])
                          + A[j, 0, 2] * (A[j, 1, 0] * A[j, 2, 1] - A[j, 1, 1] * A[j, 2, 0]))
        return s, det


def _numpy_svals_det(A: Array) -> tuple[Array, Array]:
    """numpy's singular values (m, d) and determinants (m,)."""
    s = np.asarray(singular_values(A), dtype=np.float64)  # remembered: the loop checks this map again
    return s, np.asarray(np.linalg.det(A), dtype=np.float64)


def fast_svals_det3(A: Array) -> tuple[Array, Array]:
    """Singular values (m, 3), descending, and determinants (m,) of ``A`` (m, 3, 3) by the numba pass.

    Accurate to rounding relative to ``σmax`` (so ``σmin`` to about ``ε (σmax/σmin)²`` relative); numpy's
    when numba is missing.
    """
    if not kernels.AVAILABLE:
        return _numpy_svals_det(A)
    s, det = _svals_det3(np.ascontiguousarray(A, dtype=np.float64))
    return np.asarray(s, dtype=np.float64), np.asarray(det, dtype=np.float64)


def _deciders(kind: str, s: Array) -> NDArray[np.bool_]:
    """The elements whose singular values can decide ``kind``'s check (within :data:`EXTREME_RTOL` of it)."""
    big = s[:, 0] >= (1.0 - EXTREME_RTOL) * s[:, 0].max()
    small = s[:, -1] <= (1.0 + EXTREME_RTOL) * s[:, -1].min()
    if kind != "bcd":
        return np.asarray(big | small, dtype=np.bool_)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s[:, -1] > 0.0, s[:, 0] / s[:, -1], np.inf)
    top = ratio.max()
    pick = ratio >= (1.0 - EXTREME_RTOL) * top if np.isfinite(top) else ~np.isfinite(ratio)
    return np.asarray(pick, dtype=np.bool_)


def svals_det(kind: str, A: Array) -> tuple[Array, Array]:
    """Singular values (m, d) and determinants (m,) for the bound check of ``kind``.

    Numpy's SVD and det below :data:`MIN_ELEMENTS` elements or for d ≠ 3. Otherwise the numba pass,
    with numpy's values for the elements that decide the check (:func:`_deciders`) and for every
    determinant below ``DET_RTOL σmax³``: the maximum ratio, the largest σmax, the smallest σmin and
    the sign test are numpy's.
    """
    if A.shape[0] < MIN_ELEMENTS or A.shape[1:] != (3, 3) or not kernels.AVAILABLE:
        return _numpy_svals_det(A)
    s, det = fast_svals_det3(A)
    redo = np.flatnonzero(_deciders(kind, s))
    if redo.size:
        s[redo] = np.linalg.svd(A[redo], compute_uv=False)
    near = np.flatnonzero(np.abs(det) <= DET_RTOL * s[:, 0] ** 3)
    if near.size:
        det[near] = np.linalg.det(A[near])
    return s, det
