"""The ADMM's z- and dual updates of the σmax and σmin copies in one numba pass (3×3, parallel over elements).

:meth:`singval.solvers.admm.loop.AdmmLoop._step` does, per copy ``c``, over-relaxation
``A_c = α A + (1 − α) Z_c``, ``s_c = α t_c + (1 − α) T_c``, the projection of ``(A_c + U_c, s_c + u_c)``
(:mod:`.kernels`) and the dual update ``U_c += A_c − Z_c'``, ``u_c += s_c − T_c'``. In numpy that is a dozen
(m, 3, 3) temporaries per iteration, each a pass through memory: at 972,000 tets (72 MB per stack) those
lines took more of the iteration than the projections (py-spy, ``benchmarks/scale.py --sizes 1M``). Here each
element is read once and written once, with the same floating-point operations in the same order as the
numpy lines, so the iterates are the same to the last bit (tested).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from singval import linalg3
from singval.solvers.admm import kernels

Array = NDArray[np.float64]

__all__ = ["AVAILABLE", "relax_project_dual3"]

AVAILABLE = kernels.AVAILABLE

if AVAILABLE:
    import numba as nb

    from singval.solvers.admm.kernels import _anchored_min_into, _chunk, _sigma_max_into, compile_pair

    @nb.njit(cache=True, inline="always")
    def _relaxed(A: Array, Z: Array, U: Array, j: int, alpha: float, a: Array, y: Array) -> None:
        """``a = α A[j] + (1 − α) Z[j]`` (3, 3) and ``y[0] = a + U[j]`` (``y`` of shape (1, 3, 3))."""
        beta = 1 - alpha
        for p in range(3):
            for q in range(3):
                v = alpha * A[j, p, q] + beta * Z[j, p, q]
                a[p, q] = v
                y[0, p, q] = v + U[j, p, q]

    @nb.njit(cache=True, inline="always")
    def _dual_into(a: Array, Z: Array, U: Array, j: int) -> None:
        """``U[j] += a − Z[j]``."""
        for p in range(3):
            for q in range(3):
                U[j, p, q] = U[j, p, q] + (a[p, q] - Z[j, p, q])

    def _fused_body(A: Array, alpha: float, fixed: bool, R: Array, Z1: Array, U1: Array, T1: Array, u1: Array,
                    t1: Array, Z2: Array, U2: Array, T2: Array, u2: Array,
                    t2: Array) -> tuple[Array, Array, Array, Array]:  # pragma: no cover - compiled
        m = A.shape[0]
        Z1n = np.empty_like(Z1)
        Z2n = np.empty_like(Z2)
        T1n = np.empty_like(T1)
        T2n = np.empty_like(T2)
        beta = 1 - alpha
        nchunks = max(1, min(m, 64))
        for ch in nb.prange(nchunks):
            lo, hi = _chunk(ch, m, nchunks)
            a = np.empty((3, 3))
            y = np.empty((1, 3, 3))
            g = np.empty((3, 3))
            v = np.empty((3, 3))
            W = np.empty((3, 3))
            M = np.empty((3, 3))
            sv = np.empty(3)
            order = np.empty(3, dtype=np.int64)
            for j in range(lo, hi):
                # the σmax copy
                _relaxed(A, Z1, U1, j, alpha, a, y)
                s1 = alpha * t1[j] + beta * T1[j]
                tp = _sigma_max_into(y, 0, s1 + u1[j], fixed, g, v, W, sv, order, Z1n, j)
                T1n[j] = t1[j] if fixed else tp
                _dual_into(a, Z1n, U1, j)
                u1[j] = u1[j] + (s1 - T1n[j])
                # the σmin copy, anchored at R[j]
                _relaxed(A, Z2, U2, j, alpha, a, y)
                s2 = alpha * t2[j] + beta * T2[j]
                sp = _anchored_min_into(y, 0, s2 + u2[j], R, j, fixed, g, v, W, M, sv, order, Z2n)
                T2n[j] = t2[j] if fixed else sp
                _dual_into(a, Z2n, U2, j)
                u2[j] = u2[j] + (s2 - T2n[j])
        return Z1n, T1n, Z2n, T2n

    _fused_par, _fused_ser = compile_pair(_fused_body)


def relax_project_dual3(A: Array, alpha: float, fixed: bool, R: Array, Z1: Array, U1: Array, T1: Array,
                        u1: Array, t1: Array, Z2: Array, U2: Array, T2: Array, u2: Array,
                        t2: Array) -> tuple[Array, Array, Array, Array]:
    """One z- and dual update of both copies for (m, 3, 3) stacks.

    Parameters
    ----------
    A : ndarray, shape (m, 3, 3)
        The differentials of the x-update's map.
    alpha : float
        Over-relaxation.
    fixed : bool
        Fixed bounds (bi): the scalars stay ``t1``, ``t2``.
    R : ndarray, shape (m, 3, 3)
        The anchors of the σmin copy.
    Z1, U1, Z2, U2 : ndarray, shape (m, 3, 3)
        The copies (read) and their scaled duals (updated in place).
    T1, u1, t1, T2, u2, t2 : ndarray, shape (m,)
        The copies' scalars (read), their duals (updated in place) and the θ-update's scalars.

    Returns
    -------
    Z1, T1, Z2, T2 : ndarray, shapes (m, 3, 3), (m,), (m, 3, 3), (m,)
        The new copies (new arrays: the old ones stay for the residuals).
    """
    fn = _fused_par if linalg3.use_parallel(len(A)) else _fused_ser
    return fn(A, float(alpha), bool(fixed), R, Z1, U1, T1, u1, t1, Z2, U2, T2, u2, t2)
