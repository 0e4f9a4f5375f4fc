"""Energies written in the singular values: LSCM-3D and its ℓ1 version L1CM (paper §6.1)."""

from __future__ import annotations

import cvxpy as cp

from singval.maps import SimplicialMap

__all__ = ["lscm", "l1cm"]


def lscm(fmap: SimplicialMap) -> cp.Expression:
    """Least-squares conformal energy in 3D, ``Σ_j (σmax(A_j) - σmin(A_j))² |t_j|``.

    ``σmin`` is the anchored minorant on ``fmap.anchor``; the ``pos`` is exact
    since ``σmax ≥ σmin ≥`` the minorant, and makes the square DCP.

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    gap = cp.pos(fmap.sigma_max - fmap.sigma_min)
    return fmap.volumes @ cp.square(gap)


def l1cm(fmap: SimplicialMap) -> cp.Expression:
    """Sparse conformal energy ``Σ_j (σmax(A_j) - σmin(A_j)) |t_j|``.

    Returns
    -------
    cvxpy.Expression, shape ()
    """
    return fmap.volumes @ (fmap.sigma_max - fmap.sigma_min)
