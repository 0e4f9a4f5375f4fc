"""Closed-form Euclidean projections for stacks of small matrices, batched in numpy.

* :func:`project_sigma_max_epigraph`: onto ``{(Z, t) : σmax(Z) <= t}`` (SVD, then the
  sort-based projection onto the epigraph of the max of the singular values).
* :func:`project_anchored_min`: onto ``{(Z, s) : λmin(sym(Rᵀ Z)) >= s}``, i.e. ``R·C_s``
  (rotate by ``Rᵀ``, ``eigh`` of the symmetric part, the sort-based projection onto the
  hypograph of the min of the eigenvalues, keep the skew part, rotate back).
* :func:`project_ball`: onto ``{Z : Σ_j w_j ||Z_j||² <= B}``.

Elements that already satisfy their constraint are detected without a decomposition
(Sylvester's criterion on 3×3 or 2×2 matrices) and left untouched.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = ["anchored_rebuild", "anchored_split", "is_positive_definite", "project_anchored_min", "project_ball",
           "project_sigma_max_epigraph"]


def _det3(S: Array) -> Array:
    """Determinants of (m, 3, 3) stacks by cofactors (much faster than LAPACK per matrix)."""
    return (S[:, 0, 0] * (S[:, 1, 1] * S[:, 2, 2] - S[:, 1, 2] * S[:, 2, 1])
            - S[:, 0, 1] * (S[:, 1, 0] * S[:, 2, 2] - S[:, 1, 2] * S[:, 2, 0])
            + S[:, 0, 2] * (S[:, 1, 0] * S[:, 2, 1] - S[:, 1, 1] * S[:, 2, 0]))


def is_positive_definite(S: Array) -> NDArray[np.bool_]:
    """Sylvester's criterion for symmetric (m, d, d) stacks, d in {1, 2, 3}."""
    d = S.shape[-1]
    a = S[:, 0, 0]
    if d == 1:
        return a > 0
    m2 = a * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
    if d == 2:
        return (a > 0) & (m2 > 0)
    return (a > 0) & (m2 > 0) & (_det3(S) > 0)


def _epigraph_of_max(v: Array, t: Array) -> tuple[Array, Array]:
    """Project (v, t) with v (m, d) sorted descending, v >= 0, onto {0 <= v_i <= t}."""
    m, d = v.shape
    csum = np.cumsum(v, axis=1)
    j = np.arange(1, d + 1)
    cand = (t[:, None] + csum) / (j + 1)  # t' if the j largest are clipped
    nxt = np.concatenate([v[:, 1:], np.full((m, 1), -np.inf)], axis=1)
    valid = (v > cand) & (cand >= nxt)
    first = np.argmax(valid, axis=1)
    tp = cand[np.arange(m), first]
    tp = np.where(valid.any(axis=1), tp, t)
    tp = np.maximum(tp, 0.0)
    return np.minimum(v, tp[:, None]), tp


def _hypograph_of_min(lam: Array, s: Array) -> tuple[Array, Array]:
    """Project (λ, s) with λ (m, d) sorted ascending onto {λ_i >= s}."""
    m, d = lam.shape
    csum = np.cumsum(lam, axis=1)
    j = np.arange(1, d + 1)
    cand = (s[:, None] + csum) / (j + 1)
    nxt = np.concatenate([lam[:, 1:], np.full((m, 1), np.inf)], axis=1)
    valid = (lam < cand) & (cand <= nxt)
    first = np.argmax(valid, axis=1)
    sp_ = np.where(valid.any(axis=1), cand[np.arange(m), first], s)
    return np.maximum(lam, sp_[:, None]), sp_


def project_sigma_max_epigraph(Y: Array, t: Array, *, fixed_t: bool = False) -> tuple[Array, Array]:
    """Project ``(Y_j, t_j)`` onto ``{σmax(Z) <= t}`` (or, with ``fixed_t``, ``Y_j`` onto ``σmax <= t_j``).

    Parameters
    ----------
    Y : ndarray, shape (m, d, d)
    t : ndarray, shape (m,)
    fixed_t : bool
        Keep ``t`` (a bound, not a variable): clamp the singular values at ``t``.

    Returns
    -------
    Z : ndarray, shape (m, d, d)
    t : ndarray, shape (m,)
    """
    Z = Y.copy()
    t_out = t.copy()
    d = Y.shape[-1]
    tt = np.maximum(t, 0.0)
    # σmax(Y) <= t  <=>  t² I - YᵀY ⪰ 0 (t >= 0): skip those without an SVD
    G = tt[:, None, None] ** 2 * np.eye(d) - np.swapaxes(Y, 1, 2) @ Y
    bad = ~(is_positive_definite(G) & (t > 0))
    if not fixed_t:
        bad |= t < 0
    idx = np.flatnonzero(bad)
    if idx.size == 0:
        return Z, t_out
    # Singular values and right vectors from eigh(YᵀY); then Z = Y V diag(σ'/σ) Vᵀ needs no U,
    # and the ratio is 1 for every σ that is not clipped (so small σ are never divided by).
    Yb = Y[idx]
    lam, Vm = np.linalg.eigh(np.swapaxes(Yb, 1, 2) @ Yb)  # ascending
    sv = np.sqrt(np.maximum(lam[:, ::-1], 0.0))  # descending
    Vm = Vm[:, :, ::-1]
    if fixed_t:
        sv_new, t_new = np.minimum(sv, tt[idx, None]), t[idx]
    else:
        sv_new, t_new = _epigraph_of_max(sv, t[idx])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(sv_new < sv, sv_new / np.where(sv > 0, sv, 1.0), 1.0)
    Z[idx] = Yb @ (Vm @ (ratio[:, :, None] * np.swapaxes(Vm, 1, 2)))
    t_out[idx] = t_new
    return Z, t_out


def project_anchored_min(Y: Array, s: Array, R: Array, *, fixed_s: bool = False) -> tuple[Array, Array]:
    """Project ``(Y_j, s_j)`` onto ``{λmin(sym(R_jᵀ Z)) >= s}`` (``fixed_s``: ``s`` is a bound).

    Parameters
    ----------
    Y : ndarray, shape (m, d, d)
    s : ndarray, shape (m,)
    R : ndarray, shape (m, d, d)
        Rotations (the anchors).
    fixed_s : bool

    Returns
    -------
    Z : ndarray, shape (m, d, d)
    s : ndarray, shape (m,)
    """
    B, S, idx = anchored_split(Y, s, R)
    Z = Y.copy()
    s_out = s.copy()
    if idx.size == 0:
        return Z, s_out
    lam, P = np.linalg.eigh(S[idx])
    if fixed_s:
        lam_new, s_new = np.maximum(lam, s[idx, None]), s[idx]
    else:
        lam_new, s_new = _hypograph_of_min(lam, s[idx])
    anchored_rebuild(Z, R, B, idx, P, lam_new)
    s_out[idx] = s_new
    return Z, s_out


def anchored_split(Y: Array, s: Array, R: Array) -> tuple[Array, Array, NDArray[np.intp]]:
    """``B = Rᵀ Y`` and ``S = sym(B)`` per element, and the elements with ``λmin(S) < s`` (to project).

    Shapes: ``Y``, ``R`` (m, d, d), ``s`` (m,) → ``B``, ``S`` (m, d, d), indices (k,).
    """
    d = Y.shape[-1]
    B = np.swapaxes(R, 1, 2) @ Y
    S = 0.5 * (B + np.swapaxes(B, 1, 2))
    ok = is_positive_definite(S - s[:, None, None] * np.eye(d))
    return B, S, np.flatnonzero(~ok)


def anchored_rebuild(Z: Array, R: Array, B: Array, idx: NDArray[np.intp], P: Array, lam_new: Array) -> None:
    """``Z[idx] = R (P diag(λ') Pᵀ + skew(B))`` in place: the new symmetric part, the skew part kept.

    ``P`` (k, d, d) are the eigenvectors of ``sym(B[idx])``, ``lam_new`` (k, d) the new eigenvalues.
    """
    K = 0.5 * (B[idx] - np.swapaxes(B[idx], 1, 2))
    Z[idx] = R[idx] @ (P @ (lam_new[:, :, None] * np.swapaxes(P, 1, 2)) + K)


def project_ball(Y: Array, w: Array, bound: float) -> Array:
    """Project onto ``{Z : Σ_j w_j ||Z_j||_F² <= bound}`` in the ``w``-weighted norm.

    Parameters
    ----------
    Y : ndarray, shape (m, d, d)
    w : ndarray, shape (m,)
    bound : float

    Returns
    -------
    ndarray, shape (m, d, d)
    """
    norm2 = float(np.sum(w * np.sum(Y * Y, axis=(1, 2))))
    if norm2 <= bound:
        return Y
    return np.asarray(Y * np.sqrt(bound / norm2), dtype=np.float64)
