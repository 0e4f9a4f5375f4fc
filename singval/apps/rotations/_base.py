"""Shared pieces of the rotation apps: input checks, the chain (discrete curve) problem, solver settings."""

from __future__ import annotations

import logging
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from singval.atoms import Anchor, sigma_min
from singval.errors import ParameterValueError, ShapeError
from singval.iterate import Result, solve
from singval.options.rotations import ROTATION_ATOL, ROTATION_LOOP
from singval.rotations import project_to_rotations

log = logging.getLogger("singval.apps.rotations")

# Inputs count as rotations when max |RᵀR − I| <= ROTATION_ATOL and |det R − 1| <= ROTATION_ATOL
# (singval.options.ROTATION_ATOL, the config's matrix: check too).

#: Loop settings for accurate interior-point solvers: stop on the step only. The re-anchoring
#: converges linearly here (factor ≈ 0.2 per solve); the objective changes quadratically in the
#: remaining error, so the default objective test stops ~1e-2° short of SLERP.
_IPM_LOOP: dict[str, Any] = {"tol": 1e-13, "step_tol": 1e-6, "max_iters": ROTATION_LOOP.max_iters,
                              "anchor_mode": "constant"}
#: First-order solvers (SCS) cannot resolve steps of 1e-6: keep singval's own per-solver defaults.
_FIRST_ORDER_LOOP: dict[str, Any] = {"max_iters": ROTATION_LOOP.max_iters, "anchor_mode": "constant"}
_FIRST_ORDER = {"SCS"}

_DEFAULT_SOLVER = "CLARABEL"

Array = NDArray[np.float64]


def _main(results: list[Result]) -> int:
    return int(sum(r.n_iterations for r in results))


def _as_rotations(R: Any, name: str, atol: float = ROTATION_ATOL) -> tuple[Array, bool]:
    """``(…, 3, 3)`` float array of exact rotations from an array or a Rotation; whether it was a Rotation."""
    is_rot = isinstance(R, Rotation)
    A = np.asarray(R.as_matrix() if is_rot else R, dtype=float)
    if A.ndim < 2 or A.shape[-2:] != (3, 3):
        raise ShapeError(f"{name} must be a 3x3 rotation or a stack (..., 3, 3); got shape {A.shape}.")
    flat = A.reshape(-1, 3, 3)
    finite = np.isfinite(flat).all(axis=(1, 2))
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise ParameterValueError(f"{name}[{_index(A, i)}] contains NaN or inf; give finite rotations.")
    orth = np.abs(np.swapaxes(flat, 1, 2) @ flat - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(flat)
    bad = (orth > atol) | (np.abs(det - 1.0) > atol)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterValueError(
            f"{name}[{_index(A, i)}] is not a rotation: max|RᵀR − I| = {orth[i]:.3g}, det = {det[i]:.6g} "
            f"(need both within {atol:g} of a rotation; {int(bad.sum())} bad in all). "
            "Pass rotation matrices (det +1), e.g. via singval.rotations.project_to_rotations or "
            "scipy.spatial.transform.Rotation."
        )
    # Exact rotations for the solver's constants (they were within atol already).
    return project_to_rotations(A), is_rot


def _index(A: Array, flat_index: int) -> str:
    lead = A.shape[:-2]
    if not lead:
        return ""
    return ", ".join(str(int(i)) for i in np.unravel_index(flat_index, lead))


def _solver_and_options(solver: str | None, loop_options: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    name = (solver or _DEFAULT_SOLVER).upper()
    opts = dict(_FIRST_ORDER_LOOP if name in _FIRST_ORDER else _IPM_LOOP)
    opts.update(loop_options)
    return name, opts


def _maybe_rotation(A: Array, as_rotation: bool) -> Array | Rotation:
    return Rotation.from_matrix(A) if as_rotation else A


def _chain_operator(nodes: list[list[int | Array]], n_vars: int, row_scale: Array) -> tuple[sp.csr_matrix, Array]:
    """Sparse ``D`` and constant ``c`` with ``D vec(X) + c`` = the scaled segment differences of every chain.

    Parameters
    ----------
    nodes : list over chains of lists of nodes; a node is a variable index (int) or a constant (3, 3)
    n_vars : int
        Matrices in the variable stack ``X`` (row-major flattening, 9 entries each).
    row_scale : ndarray, shape (n_chains,)
        Every difference of chain ``j`` is multiplied by ``row_scale[j]``.

    Returns
    -------
    D : csr_matrix, shape (9 * n_segments, 9 * n_vars) ; c : ndarray, shape (9 * n_segments,)
    """
    rows, cols, vals, consts = [], [], [], []
    seg = 0
    eye9 = np.arange(9)
    for j, chain in enumerate(nodes):
        s = float(row_scale[j])
        for i in range(len(chain) - 1):
            c = np.zeros(9)
            for node, sign in ((chain[i + 1], 1.0), (chain[i], -1.0)):
                if isinstance(node, (int, np.integer)):
                    rows.append(seg * 9 + eye9)
                    cols.append(int(node) * 9 + eye9)
                    vals.append(np.full(9, sign * s))
                else:
                    c += sign * s * np.asarray(node).ravel()
            consts.append(c)
            seg += 1
    D = sp.csr_matrix(
        (np.concatenate(vals) if vals else np.zeros(0),
         (np.concatenate(rows) if rows else np.zeros(0, int), np.concatenate(cols) if cols else np.zeros(0, int))),
        shape=(seg * 9, n_vars * 9),
    )
    return D, np.concatenate(consts) if consts else np.zeros(0)


def _chain_problem(nodes, n_vars: int, row_scale: Array, init: Array) -> tuple[cp.Problem, cp.Variable]:
    """``min ||D x + c||²`` s.t. ``σmin(X_i) ≥ 1`` for all variables, anchored at ``polar(init)``."""
    X = cp.Variable((n_vars, 3, 3), name="R")
    X.value = init
    anchor = Anchor(value=project_to_rotations(init), expr=X, name="R_anchor")
    D, c = _chain_operator(nodes, n_vars, row_scale)
    x = cp.reshape(X, (9 * n_vars,), order="C")
    prob = cp.Problem(cp.Minimize(cp.sum_squares(D @ x + c)), [sigma_min(X, anchor=anchor) >= 1])
    return prob, X


def _solve(prob: cp.Problem, solver: str, opts: dict[str, Any], what: str) -> Result:
    res = solve(prob, solver=solver, **opts)
    if res.status != "converged":
        log.warning("%s: the re-anchoring loop stopped with status %r after %d solves (%s)", what, res.status,
                    res.n_iterations, res.message or "raise max_iters or loosen step_tol/tol")
    return res


def _sigma_error(X: Array) -> float:
    if X.size == 0:
        return 0.0
    return float(np.abs(np.linalg.svd(X.reshape(-1, 3, 3), compute_uv=False) - 1.0).max())


def discrete_energy(path: ArrayLike) -> NDArray[np.float64]:
    """Discrete geodesic energy ``f = n Σ_i ||R_{i+1} − R_i||_F²`` (eq. 20).

    Parameters
    ----------
    path : array_like, shape (..., n+1, 3, 3)

    Returns
    -------
    ndarray, shape (...)
    """
    P = np.asarray(path, dtype=float)
    if P.ndim < 3 or P.shape[-2:] != (3, 3) or P.shape[-3] < 2:
        raise ShapeError(f"discrete_energy needs a path (..., n+1, 3, 3) with n >= 1; got shape {P.shape}.")
    n = P.shape[-3] - 1
    return n * ((np.diff(P, axis=-3)) ** 2).sum(axis=(-3, -2, -1))


# geodesics
