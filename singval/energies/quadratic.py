"""Quadratic energies: ARAP (with anchored rotations), AAAP, Dirichlet, soft positions."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from singval.atoms.anchor import Anchor
from singval.maps import SimplicialMap

__all__ = ["dirichlet", "arap", "aaap", "positional"]


def _quad(x: cp.Variable, H) -> cp.Expression:
    return cp.quad_form(x, H, assume_PSD=True)


def dirichlet(fmap: SimplicialMap) -> cp.Expression:
    """Dirichlet energy ``Σ_j |t_j| ||A_j||_F²`` (volumes normalised to sum 1).

    Parameters
    ----------
    fmap : SimplicialMap

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    return _quad(fmap.x, fmap.dirichlet_hessian)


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
    return _quad(fmap.x, fmap.dirichlet_hessian) - 2 * linear + fmap.d * float(fmap.volumes.sum())


def aaap(fmap: SimplicialMap) -> cp.Expression:
    """As-affine-as-possible smoothness ``Σ_{t_i ~ t_j} ||A_i - A_j||_F² (|t_i| + |t_j|)`` over face-adjacent pairs.

    Parameters
    ----------
    fmap : SimplicialMap

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    return _quad(fmap.x, fmap.aaap_hessian)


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
    return weight * cp.sum_squares(fmap.vertex_positions(vertices) - targets)
