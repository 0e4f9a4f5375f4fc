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

from singval.solvers.admm import kernels

Array = NDArray[np.float64]

__all__ = ["AVAILABLE", "prox_slack_min3"]

AVAILABLE = kernels.AVAILABLE

if AVAILABLE:
    import numba as nb

    _jacobi3 = kernels._jacobi3
    _pd3 = kernels._pd3
    _order3_desc = kernels._order3_desc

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
        u = tj  # projection of (λ, T) onto {λ_i >= T}
        csum = 0.0
        for i in range(3):
            csum += ls[i]
            cand = (tj + csum) / (i + 2)
            nxt = ls[i + 1] if i < 2 else np.inf
            if ls[i] < cand and cand <= nxt:
                u = cand
                break
        return u, u

    def _prox_body(Y: Array, tau: Array, R: Array, c: Array, fixed_s: bool  # noqa: C901 (numba: one inline body)
                   ) -> tuple[Array, Array, Array]:
        m = Y.shape[0]
        Z = Y.copy()
        T = tau.copy()
        xi = np.zeros(m)
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo = ch * m // nchunks
            hi = (ch + 1) * m // nchunks
            B = np.empty((3, 3))
            E = np.empty((3, 3))
            P = np.empty((3, 3))
            M = np.empty((3, 3))
            ls = np.empty(3)
            order = np.empty(3, dtype=np.int64)
            for j in range(lo, hi):
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += R[j, k, a] * Y[j, k, b]
                        B[a, b] = acc
                tj = tau[j]
                for a in range(3):
                    for b in range(3):
                        E[a, b] = 0.5 * (B[a, b] + B[b, a])
                if _pd3(E[0, 0] - tj, E[0, 1], E[0, 2], E[1, 1] - tj, E[1, 2], E[2, 2] - tj):
                    continue
                _jacobi3(E, P)
                _order3_desc(-E[0, 0], -E[1, 1], -E[2, 2], order)  # ascending eigenvalues
                for i in range(3):
                    ls[i] = E[order[i], order[i]]
                u, t_new = _level(ls, tj, c[j], fixed_s)
                T[j] = t_new
                xi[j] = t_new - u if t_new > u else 0.0
                for a in range(3):
                    for b in range(3):
                        M[a, b] = 0.5 * (B[a, b] - B[b, a])  # the skew part is kept
                for i in range(3):
                    li = ls[i] if ls[i] > u else u
                    col = order[i]
                    for a in range(3):
                        for b in range(3):
                            M[a, b] += li * P[a, col] * P[b, col]
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += R[j, a, k] * M[k, b]
                        Z[j, a, b] = acc
        return Z, T, xi

    _prox_par = nb.njit(cache=True, parallel=True)(_prox_body)
    _prox_ser = nb.njit(cache=True, parallel=False)(_prox_body)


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
    fn = _prox_par if len(Y) >= kernels.PARALLEL_MIN_ELEMENTS else _prox_ser
    args = (np.ascontiguousarray(Y, dtype=np.float64), np.ascontiguousarray(tau, dtype=np.float64),
            np.ascontiguousarray(R, dtype=np.float64), np.ascontiguousarray(c, dtype=np.float64))
    return fn(*args, bool(fixed_s))
