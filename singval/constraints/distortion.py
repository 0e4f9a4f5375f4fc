"""Bounded isometry (bi), bounded scaled isometry (bsi), bounded conformal distortion (bcd),
the eqc feasibility problem (paper eq. 15) and hard positional constraints."""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from singval.errors import BoundError
from singval.maps import SimplicialMap
from singval.structure import FixedEntries, SingularValueBound, tag

__all__ = ["bi", "bsi", "bcd", "eqc", "positions", "fix_coordinates", "EqcProblem", "BsiScale"]

Bound = float | cp.Parameter


def _check_k(k: Bound, name: str) -> None:
    value = k.value if isinstance(k, cp.Parameter) else k
    if value is None or not np.isfinite(value) or value < 1:
        raise BoundError(f"{name}: the bound k must be a finite number >= 1; got {value}.")


def bi(fmap: SimplicialMap, k: Bound) -> list[cp.Constraint]:
    """k-bounded isometry: ``1/k <= σmin(A_j) <= σmax(A_j) <= k`` (and ``det A_j > 0``).

    Parameters
    ----------
    fmap : SimplicialMap
    k : float or cvxpy.Parameter, >= 1

    Returns
    -------
    list of cvxpy.Constraint
    """
    _check_k(k, "bi")
    inv = 1.0 / k if not isinstance(k, cp.Expression) else cp.inv_pos(k)
    info = SingularValueBound("bi", fmap, k)
    return [tag(fmap.sigma_max <= k, info), tag(fmap.sigma_min >= inv, info)]


@dataclass
class BsiScale:
    """The global scale of a bsi constraint: ``s/k <= σmin <= σmax <= s k``."""

    s: cp.Variable
    constraints: list[cp.Constraint]


def bsi(fmap: SimplicialMap, k: Bound) -> BsiScale:
    """k-bounded scaled isometry with a global scale variable ``s > 0``.

    Parameters
    ----------
    fmap : SimplicialMap
    k : float or cvxpy.Parameter, >= 1

    Returns
    -------
    BsiScale
        The scale variable and the constraints ``σmax <= s k``, ``σmin >= s / k``.
    """
    _check_k(k, "bsi")
    s = cp.Variable(nonneg=True, name="bsi_scale")
    if isinstance(k, cp.Expression):
        cons = [fmap.sigma_max <= s * k, fmap.sigma_min >= s * cp.inv_pos(k)]
    else:
        cons = [fmap.sigma_max <= s * k, fmap.sigma_min >= s / k]
    info = SingularValueBound("bsi", fmap, k, scale=s)
    return BsiScale(s, [tag(c, info) for c in cons])


def bcd(fmap: SimplicialMap, k: Bound) -> list[cp.Constraint]:
    """k-bounded conformal distortion: ``σmax(A_j) <= k σmin(A_j)`` (and ``det A_j > 0``).

    Parameters
    ----------
    fmap : SimplicialMap
    k : float or cvxpy.Parameter, >= 1

    Returns
    -------
    list of cvxpy.Constraint
    """
    _check_k(k, "bcd")
    return [tag(fmap.sigma_max <= k * fmap.sigma_min, SingularValueBound("bcd", fmap, k))]


@dataclass
class EqcProblem:
    """Paper eq. 15 for a fixed ``k``: minimise ``τ`` s.t. ``σmax(A_j) <= k σmin(A_j) + τ``."""

    k: cp.Parameter
    tau: cp.Variable
    constraints: list[cp.Constraint]

    @property
    def objective(self) -> cp.Minimize:
        """``minimise τ``."""
        return cp.Minimize(self.tau)


def eqc(fmap: SimplicialMap, k0: float = 50.0) -> EqcProblem:
    """The eqc feasibility problem with ``k`` a Parameter (reset by the outer loop, no rebuild).

    Parameters
    ----------
    fmap : SimplicialMap
    k0 : float
        Initial conformal bound (the paper uses 50).

    Returns
    -------
    EqcProblem
    """
    _check_k(k0, "eqc")
    k = cp.Parameter(nonneg=True, value=float(k0), name="eqc_k")
    tau = cp.Variable(name="eqc_tau")
    con = tag(fmap.sigma_max <= k * fmap.sigma_min + tau, SingularValueBound("eqc", fmap, k, tau=tau))
    return EqcProblem(k, tau, [con])


def positions(fmap: SimplicialMap, vertices: ArrayLike, targets: ArrayLike | cp.Expression) -> list[cp.Constraint]:
    """Hard positional constraints ``u_i = target_i``.

    Parameters
    ----------
    fmap : SimplicialMap
    vertices : array_like of int, shape (k,)
    targets : array_like or cvxpy.Parameter, shape (k, d)

    Returns
    -------
    list of cvxpy.Constraint
    """
    idx = np.asarray(vertices, dtype=np.int64).ravel()
    cols = (idx[:, None] * fmap.d + np.arange(fmap.d)).ravel()
    con = fmap.vertex_positions(idx) == targets

    def values() -> np.ndarray:
        t = targets.value if isinstance(targets, cp.Expression) else targets
        return np.asarray(t, dtype=float).ravel()

    return [tag(con, FixedEntries(fmap.x, cols, values))]


def fix_coordinates(fmap: SimplicialMap, vertices: ArrayLike, axes: ArrayLike,
                    values: ArrayLike | cp.Expression) -> list[cp.Constraint]:
    """Hard constraints on single coordinates, ``u_i[a_i] = value_i`` (e.g. a vertex kept on a cube face).

    Parameters
    ----------
    fmap : SimplicialMap
    vertices : array_like of int, shape (k,)
    axes : array_like of int, shape (k,)
        The coordinate (0..d-1) fixed for each vertex.
    values : array_like or cvxpy.Parameter, shape (k,)

    Returns
    -------
    list of cvxpy.Constraint
    """
    idx = np.asarray(vertices, dtype=np.int64).ravel()
    ax = np.asarray(axes, dtype=np.int64).ravel()
    if idx.shape != ax.shape or (ax.size and (ax.min() < 0 or ax.max() >= fmap.d)):
        raise BoundError(f"fix_coordinates: need one axis in 0..{fmap.d - 1} per vertex; got {ax.shape} axes "
                         f"for {idx.shape} vertices.")
    cols = idx * fmap.d + ax
    con = fmap.x[cols] == values

    def current() -> np.ndarray:
        v = values.value if isinstance(values, cp.Expression) else values
        return np.asarray(v, dtype=float).ravel()

    return [tag(con, FixedEntries(fmap.x, cols, current))]
