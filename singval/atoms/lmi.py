"""Sparse operators that assemble batched LMIs from flattened matrix stacks.

All stacks are flattened row-major: ``vec(A)[j*d*d + a*d + b] = A[j, a, b]``.
These operators are constants of the problem size (``sigma_max``) or of the
anchors (``sigma_min``); building them is vectorised and linear in ``m``.
"""

from __future__ import annotations

from functools import lru_cache

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["sigma_max_lmi_ops", "scaled_identity_op", "anchored_product_op", "sigma_max_lmi", "sigma_min_lmi"]


@lru_cache(maxsize=32)
def sigma_max_lmi_ops(m: int, d: int) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Operators ``P, Q`` with ``vec(M) = P @ vec(A) + Q @ t`` and ``M_j = [[t_j I, A_j], [A_jᵀ, t_j I]]``.

    Parameters
    ----------
    m : int
        Number of matrices in the stack.
    d : int
        Matrix size.

    Returns
    -------
    P : csr_matrix, shape (m*4*d*d, m*d*d)
    Q : csr_matrix, shape (m*4*d*d, m)
    """
    n2 = 2 * d
    j = np.arange(m)[:, None, None]
    a = np.arange(d)[None, :, None]
    b = np.arange(d)[None, None, :]
    col = (j * d * d + a * d + b).ravel()
    upper = (j * n2 * n2 + a * n2 + (d + b)).ravel()  # block (0, 1): A
    lower = (j * n2 * n2 + (d + b) * n2 + a).ravel()  # block (1, 0): Aᵀ
    rows = np.concatenate([upper, lower])
    cols = np.concatenate([col, col])
    P = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(m * n2 * n2, m * d * d))
    i = np.arange(n2)[None, :]
    qrows = (np.arange(m)[:, None] * n2 * n2 + i * (n2 + 1)).ravel()
    qcols = np.repeat(np.arange(m), n2)
    Q = sp.csr_matrix((np.ones(qrows.size), (qrows, qcols)), shape=(m * n2 * n2, m))
    return P, Q


@lru_cache(maxsize=32)
def scaled_identity_op(m: int, d: int) -> sp.csr_matrix:
    """Operator ``Q`` with ``vec(s_j I)_j = Q @ s``.

    Parameters
    ----------
    m, d : int

    Returns
    -------
    csr_matrix, shape (m*d*d, m)
    """
    rows = (np.arange(m)[:, None] * d * d + np.arange(d)[None, :] * (d + 1)).ravel()
    cols = np.repeat(np.arange(m), d)
    return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(m * d * d, m))


def anchored_product_op(R: NDArray[np.float64]) -> sp.csr_matrix:
    """Operator ``L`` with ``vec(R_jᵀ A_j)_j = L @ vec(A)`` for constant rotations ``R``.

    Parameters
    ----------
    R : ndarray, shape (m, d, d)

    Returns
    -------
    csr_matrix, shape (m*d*d, m*d*d)
        ``(R_jᵀ A_j)[a, b] = Σ_c R_j[c, a] A_j[c, b]``: ``d`` entries per row.
    """
    m, d, _ = R.shape
    j = np.arange(m)[:, None, None, None]
    a = np.arange(d)[None, :, None, None]
    b = np.arange(d)[None, None, :, None]
    c = np.arange(d)[None, None, None, :]
    shape = (m, d, d, d)
    rows = np.broadcast_to(j * d * d + a * d + b, shape).ravel()
    cols = np.broadcast_to(j * d * d + c * d + b, shape).ravel()
    vals = np.broadcast_to(np.swapaxes(R, 1, 2)[:, :, None, :], shape).ravel()  # R[j, c, a]
    return sp.csr_matrix((vals, (rows, cols)), shape=(m * d * d, m * d * d))


def _flat(expr: cp.Expression) -> cp.Expression:
    """Row-major flattening of a (d, d) or (m, d, d) expression."""
    return cp.reshape(expr, (int(np.prod(expr.shape)),), order="C")


def _as_vector(t: cp.Expression, m: int) -> cp.Expression:
    return t if tuple(t.shape) == (m,) else cp.reshape(t, (m,), order="C")


def sigma_max_lmi(A: cp.Expression, t: cp.Expression) -> cp.Constraint:
    """The batched LMI ``[[t_j I, A_j], [A_jᵀ, t_j I]] ⪰ 0``, i.e. ``σmax(A_j) <= t_j``.

    Parameters
    ----------
    A : cvxpy.Expression, shape (d, d) or (m, d, d)
    t : cvxpy.Expression, shape () or (m,)

    Returns
    -------
    cvxpy.Constraint
        One PSD constraint on a ``(2d, 2d)`` or ``(m, 2d, 2d)`` expression.
    """
    d = A.shape[-1]
    m = int(np.prod(A.shape[:-2], dtype=int))
    P, Q = sigma_max_lmi_ops(m, d)
    M = P @ _flat(A) + Q @ _as_vector(t, m)
    con: cp.Constraint = cp.reshape(M, (*A.shape[:-2], 2 * d, 2 * d), order="C") >> 0
    return con


def sigma_min_lmi(A: cp.Expression, s: cp.Expression, R: NDArray[np.float64] | cp.Expression) -> cp.Constraint:
    """The batched LMI ``sym(R_jᵀ A_j) ⪰ s_j I``, i.e. ``A_j ∈ R_j·C_{s_j}``.

    Parameters
    ----------
    A : cvxpy.Expression, shape (d, d) or (m, d, d)
    s : cvxpy.Expression, shape () or (m,)
    R : ndarray or cvxpy.Expression (e.g. an Anchor), shape like ``A``
        Constant rotations are baked into a sparse operator (compiles in linear
        time); a Parameter stays symbolic (DPP; for a few matrices only).

    Returns
    -------
    cvxpy.Constraint
        One PSD constraint (CVXPY's PSD constrains the symmetric part).
    """
    d = A.shape[-1]
    m = int(np.prod(A.shape[:-2], dtype=int))
    shift = scaled_identity_op(m, d) @ _as_vector(s, m)
    if isinstance(R, cp.Expression):
        RtA = _flat(R.T @ A) if R.ndim == 2 else cp.hstack([_flat(R[j].T @ A[j]) for j in range(m)])
    else:
        RtA = anchored_product_op(np.asarray(R, dtype=float).reshape(m, d, d)) @ _flat(A)
    con: cp.Constraint = cp.reshape(RtA - shift, tuple(A.shape), order="C") >> 0
    return con
