"""numba kernels for the ADMM's per-element projections (3×3), parallel over elements.

Same mathematics as :mod:`singval.solvers.admm.projections` (which stays the reference and the
fallback when numba is missing or for d = 2): for each element a cyclic Jacobi eigen-solver on a
symmetric 3×3 matrix, the sort-based epigraph/hypograph projection of the eigen/singular values, and
the reconstruction — in one pass without numpy temporaries, using every core.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from singval import linalg3

if linalg3.AVAILABLE:
    import numba as nb

Array = NDArray[np.float64]

__all__ = ["AVAILABLE", "PARALLEL_MIN_ELEMENTS", "compile_pair", "project_sigma_max_epigraph3", "project_anchored_min3"]

PARALLEL_MIN_ELEMENTS = linalg3.PARALLEL_MIN_ELEMENTS
AVAILABLE = linalg3.AVAILABLE
compile_pair = linalg3.compile_pair

if AVAILABLE:
    # the 3×3 pieces shared with svals, fused, phase1_kernels and the rotations (inlined by numba)
    _chunk = linalg3._chunk
    _jacobi3 = linalg3._jacobi3
    _order3_desc = linalg3._order3_desc
    _tmul_pair = linalg3._tmul_pair
    _mul_pair = linalg3._mul_pair

    @nb.njit(cache=True, inline="always")
    def _pd3(s00: float, s01: float, s02: float, s11: float, s12: float, s22: float) -> bool:
        if s00 <= 0.0:
            return False
        m2 = s00 * s11 - s01 * s01
        if m2 <= 0.0:
            return False
        det = s00 * (s11 * s22 - s12 * s12) - s01 * (s01 * s22 - s12 * s02) + s02 * (s01 * s12 - s11 * s02)
        return det > 0.0

    @nb.njit(cache=True, inline="always")
    def _scratch() -> tuple[Array, Array, Array, Array, Array, NDArray[np.int64]]:
        """One thread's work space: four (3, 3) matrices, a (3,) vector and a (3,) index order."""
        return (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3),
                np.empty(3, dtype=np.int64))

    @nb.njit(cache=True, inline="always")
    def _hypo_level(ls: Array, s: float) -> float:
        """Level ``u`` of the projection of ``(λ, s)`` onto ``{λ_i >= s}``, ``λ`` ascending (3,): raise to ``u``."""
        u = s
        csum = 0.0
        for i in range(3):
            csum += ls[i]
            cand = (s + csum) / (i + 2)
            nxt = ls[i + 1] if i < 2 else np.inf
            if ls[i] < cand and cand <= nxt:
                u = cand
                break
        return u

    @nb.njit(cache=True, inline="always")
    def _tmul_into(R: Array, Y: Array, j: int, out: Array) -> None:
        """``out = R[j]ᵀ Y[j]`` for stacks (m, 3, 3), into ``out`` (3, 3)."""
        _tmul_pair(R, j, Y, j, out)

    @nb.njit(cache=True, inline="always")
    def _mul_into(R: Array, M: Array, j: int, Z: Array) -> None:
        """``Z[j] = R[j] M`` for stacks (m, 3, 3) and ``M`` (3, 3)."""
        _mul_pair(R, j, M, Z, j)

    @nb.njit(cache=True, inline="always")
    def _sym_into(B: Array, E: Array) -> None:
        """``E = (B + Bᵀ)/2`` (3, 3)."""
        for a in range(3):
            for b in range(3):
                E[a, b] = 0.5 * (B[a, b] + B[b, a])

    @nb.njit(cache=True, inline="always")
    def _pd3_shifted(E: Array, s: float) -> bool:
        """Whether ``E - s I`` (symmetric 3×3) is positive definite."""
        return _pd3(E[0, 0] - s, E[0, 1], E[0, 2], E[1, 1] - s, E[1, 2], E[2, 2] - s)

    @nb.njit(cache=True, inline="always")
    def _eigen_ascending(E: Array, P: Array, ls: Array, order: NDArray[np.int64]) -> None:
        """Eigen-decomposition of the symmetric ``E`` (3, 3), in place: eigenvectors in the columns of ``P``,
        eigenvalues ascending in ``ls`` (3,), ``order`` (3,) their columns."""
        _jacobi3(E, P)
        _order3_desc(-E[0, 0], -E[1, 1], -E[2, 2], order)  # ascending eigenvalues
        for i in range(3):
            ls[i] = E[order[i], order[i]]

    @nb.njit(cache=True, inline="always")
    def _anchored_rebuild(R: Array, B: Array, P: Array, ls: Array, order: NDArray[np.int64], level: float,
                          M: Array, j: int, Z: Array) -> None:
        """``Z[j] = R[j] (skew(B) + Σ_i max(λ_i, level) p_i p_iᵀ)``, the eigenvalues raised to ``level``.

        ``P``, ``ls``, ``order`` as left by :func:`_eigen_ascending`; ``M`` (3, 3) is scratch.
        """
        for a in range(3):
            for b in range(3):
                M[a, b] = 0.5 * (B[a, b] - B[b, a])  # the skew part is kept
        for i in range(3):
            li = ls[i] if ls[i] > level else level
            col = order[i]
            for a in range(3):
                for b in range(3):
                    M[a, b] += li * P[a, col] * P[b, col]
        _mul_into(R, M, j, Z)

    @nb.njit(cache=True, inline="always")
    def _sigma_max_into(Y: Array, iy: int, tj: float, fixed_t: bool, g: Array, v: Array, W: Array,  # noqa: C901
                        sv: Array, order: NDArray[np.int64], Z: Array, iz: int) -> float:
        """``Z[iz]``: the projection of ``(Y[iy], tj)`` onto ``{σmax(Z) <= t}``; returns ``t'`` (``tj`` when
        ``fixed_t`` or already inside). ``g, v, W`` (3, 3), ``sv`` (3,), ``order`` (3,) are scratch."""
        tt = tj if tj > 0.0 else 0.0
        _tmul_pair(Y, iy, Y, iy, g)
        if tj > 0.0 and _pd3(tt * tt - g[0, 0], -g[0, 1], -g[0, 2], tt * tt - g[1, 1], -g[1, 2], tt * tt - g[2, 2]):
            for p in range(3):
                for q in range(3):
                    Z[iz, p, q] = Y[iy, p, q]
            return tj
        _jacobi3(g, v)
        _order3_desc(g[0, 0], g[1, 1], g[2, 2], order)
        for i in range(3):
            x = g[order[i], order[i]]
            sv[i] = np.sqrt(x) if x > 0.0 else 0.0
        tout = tj
        if fixed_t:
            tp = tt
        else:
            tp = tj
            csum = 0.0
            for i in range(3):
                csum += sv[i]
                cand = (tj + csum) / (i + 2)
                nxt = sv[i + 1] if i < 2 else -np.inf
                if sv[i] > cand and cand >= nxt:
                    tp = cand
                    break
            if tp < 0.0:
                tp = 0.0
            tout = tp
        for p in range(3):
            for q in range(3):
                W[p, q] = 0.0
        for i in range(3):
            s_i = sv[i]
            r = tp / s_i if (s_i > tp and s_i > 0.0) else 1.0
            col = order[i]
            for p in range(3):
                for q in range(3):
                    W[p, q] += r * v[p, col] * v[q, col]
        _mul_pair(Y, iy, W, Z, iz)
        return tout

    @nb.njit(cache=True, inline="always")
    def _anchored_min_into(Y: Array, iy: int, sj: float, R: Array, j: int, fixed_s: bool, B: Array, E: Array,
                           P: Array, M: Array, ls: Array, order: NDArray[np.int64], Z: Array) -> float:
        """``Z[j]``: the projection of ``(Y[iy], sj)`` onto ``{λmin(sym(R[j]ᵀ Z)) >= s}``; returns ``s'`` (``sj``
        when ``fixed_s`` or already inside). ``B, E, P, M`` (3, 3), ``ls`` (3,), ``order`` (3,) are scratch."""
        _tmul_pair(R, j, Y, iy, B)
        _sym_into(B, E)
        if _pd3_shifted(E, sj):
            for p in range(3):
                for q in range(3):
                    Z[j, p, q] = Y[iy, p, q]
            return sj
        _eigen_ascending(E, P, ls, order)
        sp = sj if fixed_s else _hypo_level(ls, sj)
        _anchored_rebuild(R, B, P, ls, order, sp, M, j, Z)
        return sp

    def _sigma_max_body(Y: Array, t: Array, fixed_t: bool) -> tuple[Array, Array]:
        m = Y.shape[0]
        Z = np.empty_like(Y)
        tout = np.empty_like(t)
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo, hi = _chunk(ch, m, nchunks)
            g, v, W, _, sv, order = _scratch()
            for j in range(lo, hi):
                tout[j] = _sigma_max_into(Y, j, t[j], fixed_t, g, v, W, sv, order, Z, j)
        return Z, tout

    def _anchored_min_body(Y: Array, s: Array, R: Array, fixed_s: bool) -> tuple[Array, Array]:
        m = Y.shape[0]
        Z = np.empty_like(Y)
        sout = np.empty_like(s)
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo, hi = _chunk(ch, m, nchunks)
            B, E, P, M, ls, order = _scratch()
            for j in range(lo, hi):
                sout[j] = _anchored_min_into(Y, j, s[j], R, j, fixed_s, B, E, P, M, ls, order, Z)
        return Z, sout

    _sigma_max_par, _sigma_max_ser = compile_pair(_sigma_max_body)
    _anchored_min_par, _anchored_min_ser = compile_pair(_anchored_min_body)


def project_sigma_max_epigraph3(Y: Array, t: Array, fixed_t: bool) -> tuple[Array, Array]:
    """Projection onto ``{σmax(Z) <= t}`` for (m, 3, 3) stacks (see :func:`.projections.project_sigma_max_epigraph`)."""
    fn = _sigma_max_par if linalg3.use_parallel(len(Y)) else _sigma_max_ser
    return fn(Y, t, fixed_t)


def project_anchored_min3(Y: Array, s: Array, R: Array, fixed_s: bool) -> tuple[Array, Array]:
    """Projection onto ``{λmin(sym(Rᵀ Z)) >= s}`` for (m, 3, 3) stacks.

    See :func:`.projections.project_anchored_min`.
    """
    fn = _anchored_min_par if linalg3.use_parallel(len(Y)) else _anchored_min_ser
    return fn(Y, s, R, fixed_s)
