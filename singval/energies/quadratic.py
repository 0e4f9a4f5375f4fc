"""Quadratic energies: ARAP (anchored rotations), AAAP, Dirichlet, soft positions, distance to given differentials."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from singval.atoms.anchor import Anchor
from singval.maps import SimplicialMap
from singval.structure import QuadraticInX, tag

__all__ = ["dirichlet", "arap", "aaap", "positional", "distance_to"]


def _quad(x: cp.Variable, H) -> cp.Expression:
    return cp.quad_form(x, H, assume_PSD=True)


def _tagged(expr: cp.Expression, info: QuadraticInX) -> cp.Expression:
    """Tag ``expr`` behind a ``sum`` node: CVXPY flattens nested sums, which would drop a tag on one."""
    return tag(cp.sum(expr), info)


def dirichlet(fmap: SimplicialMap) -> cp.Expression:
    """Dirichlet energy ``Σ_j |t_j| ||A_j||_F²`` (volumes normalised to sum 1).

    Parameters
    ----------
    fmap : SimplicialMap

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    return _tagged(_quad(fmap.x, fmap.dirichlet_hessian),
                   QuadraticInX(fmap.x, fmap.dirichlet_hessian, name="dirichlet"))


def arap(fmap: SimplicialMap, anchor: Anchor | None = None) -> cp.Expression:
    """As-rigid-as-possible energy ``Σ_j |t_j| ||A_j - R_j||_F²``.

    The rotations ``R_j`` are an :class:`Anchor` on ``fmap.A`` (by default the
    map's own), which the loop re-anchors to the polar rotations of ``A_j``:
    the local/global ARAP scheme is the same re-anchoring loop.

    Parameters
    ----------
    fmap : SimplicialMap
    anchor : Anchor, optional, shape (m, d, d)

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    R = fmap.anchor if anchor is None else anchor
    w = fmap.volume_weights
    linear = cp.multiply(w, cp.reshape(R, (R.size,), order="C")) @ (fmap.D @ fmap.x)
    const = fmap.d * float(fmap.volumes.sum())
    expr = _quad(fmap.x, fmap.dirichlet_hessian) - 2 * linear + const
    info = QuadraticInX(fmap.x, fmap.dirichlet_hessian, g=lambda: -2.0 * (fmap.D.T @ (w * np.asarray(R.value).ravel())),
                        c=lambda: const, name="arap")
    return _tagged(expr, info)


def aaap(fmap: SimplicialMap) -> cp.Expression:
    """As-affine-as-possible smoothness ``Σ_{t_i ~ t_j} ||A_i - A_j||_F² (|t_i| + |t_j|)`` over face-adjacent pairs.

    Parameters
    ----------
    fmap : SimplicialMap

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    return _tagged(_quad(fmap.x, fmap.aaap_hessian), QuadraticInX(fmap.x, fmap.aaap_hessian, name="aaap"))


def positional(fmap: SimplicialMap, vertices: ArrayLike, targets: ArrayLike | cp.Expression,
               weight: float = 1.0) -> cp.Expression:
    """Soft positional energy ``weight · Σ_i ||u_i - target_i||²``.

    Parameters
    ----------
    fmap : SimplicialMap
    vertices : array_like of int, shape (k,)
    targets : array_like or cvxpy.Expression (e.g. a Parameter), shape (k, d)
    weight : float

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    idx = np.asarray(vertices, dtype=np.int64).ravel()
    cols = (idx[:, None] * fmap.d + np.arange(fmap.d)).ravel()
    expr = weight * cp.sum_squares(fmap.vertex_positions(idx) - targets)

    def target_values() -> np.ndarray:
        t = targets.value if isinstance(targets, cp.Expression) else targets
        return np.asarray(t, dtype=float).ravel()

    H = sp.csr_matrix((np.full(cols.size, float(weight)), (cols, cols)), shape=(fmap.x.size, fmap.x.size))
    g = lambda: _scatter(fmap.x.size, cols, -2.0 * weight * target_values())  # noqa: E731
    c = lambda: float(weight * np.sum(target_values() ** 2))  # noqa: E731
    return _tagged(expr, QuadraticInX(fmap.x, H, g=g, c=c, name="positional"))


def _scatter(n: int, cols: np.ndarray, values: np.ndarray) -> np.ndarray:
    out = np.zeros(n)
    np.add.at(out, cols, values)
    return out


def distance_to(fmap: SimplicialMap, A_ref: ArrayLike) -> cp.Expression:
    """``Σ_j |t_j| ||A_j - A_ref_j||_F²`` as a tagged quadratic in the map's unknowns.

    Parameters
    ----------
    fmap : SimplicialMap
    A_ref : ndarray, shape (m, d, d)
        Reference differentials (e.g. of the harmonic map).

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    w = fmap.volume_weights
    a = np.asarray(A_ref, dtype=float).ravel()
    g = -2.0 * (fmap.D.T @ (w * a))
    c = float(np.sum(w * a * a))
    H = fmap.dirichlet_hessian
    expr = cp.quad_form(fmap.x, H, assume_PSD=True) + g @ fmap.x + c
    return tag(cp.sum(expr), QuadraticInX(fmap.x, H, g=lambda: g, c=lambda: c, name="distance"))
