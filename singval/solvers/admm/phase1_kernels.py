"""numba kernel for phase-I's slack step: the prox of ``c ξ`` over the slack-relaxed anchored σmin set, 3×3.

Same mathematics as :func:`singval.solvers.admm.phase1.prox_slack_min` (the numpy reference, kept as the
fallback when numba is missing and for d = 2), element by element in one pass: ``B = Rᵀ Y``, skip when
``sym(B) - τ I`` is positive definite (Sylvester), else a cyclic Jacobi eigen-solve of ``sym(B)``, the level
``u`` (water level ``Σ_i (u - λ_i)_+ = c`` when the slack is paid, else the projection onto
``λmin >= T``), ``ξ = max(T - u, 0)`` and ``Z = R (P diag(max(λ, u)) Pᵀ + skew(B))``. The numpy version
builds about ten (m, 3, 3) temporaries and a batched ``eigh`` per call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from singval import linalg3
from singval.solvers.admm import kernels

Array = NDArray[np.float64]

__all__ = ["AVAILABLE", "prox_slack_min3"]

AVAILABLE = kernels.AVAILABLE

if AVAILABLE:
    import numba as nb

    # the per-element steps shared with the anchored σmin projection (inlined by numba)
    _anchored_rebuild = kernels._anchored_rebuild
    _chunk = kernels._chunk
    _eigen_ascending = kernels._eigen_ascending
    _hypo_level = kernels._hypo_level
    _pd3_shifted = kernels._pd3_shifted
    _scratch = kernels._scratch
    _sym_into = kernels._sym_into
    _tmul_into = kernels._tmul_into

    @nb.njit(cache=True, inline="always")
    def _level(ls: Array, tj: float, cj: float, fixed_s: bool) -> tuple[float, float]:
        """(u, T) for ascending eigenvalues ``ls`` (3,), bound ``tj`` and slack price ``cj``."""
        top = tj if fixed_s else tj - cj
        need = 0.0
        for i in range(3):
            if top > ls[i]:
                need += top - ls[i]
        if need >= cj:  # the slack is paid: water level Σ (u - λ_i)_+ = c
            csum = 0.0
            u = top
            for i in range(3):
                csum += ls[i]
                cand = (cj + csum) / (i + 1)
                nxt = ls[i + 1] if i < 2 else np.inf
                if cand >= ls[i] and cand <= nxt:
                    u = cand
                    break
            return u, (tj if fixed_s else top)
        if fixed_s:
            return tj, tj
        u = _hypo_level(ls, tj)  # projection of (λ, T) onto {λ_i >= T}
        return u, u

    def _prox_body(Y: Array, tau: Array, R: Array, c: Array, fixed_s: bool
                   ) -> tuple[Array, Array, Array]:
        m = Y.shape[0]
        Z = Y.copy()
        T = tau.copy()
        xi = np.zeros(m)
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo, hi = _chunk(ch, m, nchunks)
            B, E, P, M, ls, order = _scratch()
            for j in range(lo, hi):
                tj = tau[j]
                _tmul_into(R, Y, j, B)
                _sym_into(B, E)
                if _pd3_shifted(E, tj):
                    continue
                _eigen_ascending(E, P, ls, order)
                u, t_new = _level(ls, tj, c[j], fixed_s)
                T[j] = t_new
                xi[j] = t_new - u if t_new > u else 0.0
                _anchored_rebuild(R, B, P, ls, order, u, M, j, Z)
        return Z, T, xi

    _prox_par, _prox_ser = kernels.compile_pair(_prox_body)


def prox_slack_min3(Y: Array, tau: Array, R: Array, c: Array, *, fixed_s: bool = False) -> tuple[Array, Array, Array]:
    """:func:`~singval.solvers.admm.phase1.prox_slack_min` for (m, 3, 3) stacks, compiled.

    Parameters
    ----------
    Y : ndarray, shape (m, 3, 3)
    tau : ndarray, shape (m,)
    R : ndarray, shape (m, 3, 3)
    c : ndarray, shape (m,)
    fixed_s : bool

    Returns
    -------
    Z : ndarray, shape (m, 3, 3)
    T : ndarray, shape (m,)
    xi : ndarray, shape (m,)
    """
    if not AVAILABLE:
        raise RuntimeError("numba is not installed")
    fn = _prox_par if linalg3.use_parallel(len(Y)) else _prox_ser
    args = (np.ascontiguousarray(Y, dtype=np.float64), np.ascontiguousarray(tau, dtype=np.float64),
            np.ascontiguousarray(R, dtype=np.float64), np.ascontiguousarray(c, dtype=np.float64))
    return fn(*args, bool(fixed_s))
