"""A simplicial map of a mesh as CVXPY unknowns: ``x = U.ravel()`` and ``A = D x`` (paper eq. 13).

The mesh operators (``D``, element volumes, Hessians of the quadratic energies)
are built once per map and reused: changing a bound ``k`` or a handle target
never rebuilds them.
"""

from __future__ import annotations

from functools import cached_property

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from singval.atoms import Anchor, SigmaMax, SigmaMin, sigma_max, sigma_min
from singval.errors import ShapeError
from singval.mesh import differential_operator, element_volumes, face_adjacency
from singval.rotations import project_to_rotations

__all__ = ["SimplicialMap"]


class SimplicialMap:
    """The unknown piecewise-linear map ``U`` (n, d) of a mesh ``(V, T)``.

    Parameters
    ----------
    V : ndarray, shape (n, d)
        Rest positions (d = 2 triangles in the plane, d = 3 tets).
    T : ndarray, shape (m, d+1)
        Positively oriented elements (see :func:`singval.mesh.validate`).
    U0 : ndarray, shape (n, d), optional
        Initial map (value of the variable and of the anchors); the rest positions by default.

    Attributes
    ----------
    x : cvxpy.Variable, shape (n*d,)
        ``U.ravel()`` (row-major).
    A : cvxpy.Expression, shape (m, d, d)
        Every element's differential, ``reshape(D @ x)``.
    anchor : Anchor, shape (m, d, d)
        The rotations shared by ``sigma_min`` terms and the ARAP energy on ``A``.
    """

    def __init__(self, V: ArrayLike, T: ArrayLike, U0: ArrayLike | None = None, name: str = "U") -> None:
        self.V = np.asarray(V, dtype=float)
        self.T = np.asarray(T, dtype=np.int64)
        self.n, self.d = self.V.shape
        self.m = len(self.T)
        self.D: sp.csr_matrix = differential_operator(self.V, self.T)
        self.volumes: NDArray[np.float64] = element_volumes(self.V, self.T, normalize=True)
        self.x = cp.Variable(self.n * self.d, name=name)
        self.A = cp.reshape(self.D @ self.x, (self.m, self.d, self.d), order="C")
        self.anchor = Anchor(shape=(self.m, self.d, self.d), expr=self.A, name=f"{name}_rotations")
        self.set(self.V if U0 is None else U0)

    # ------------------------------------------------------------ values
    @property
    def U(self) -> NDArray[np.float64]:
        """Current vertex positions, shape (n, d)."""
        return np.asarray(self.x.value, dtype=float).reshape(self.n, self.d)

    def set(self, U: ArrayLike, reanchor: bool = True) -> None:
        """Set the map to ``U`` (n, d) and, by default, the anchors to its polar rotations."""
        U = np.asarray(U, dtype=float)
        if U.shape != (self.n, self.d):
            raise ShapeError(f"A map of this mesh has shape {(self.n, self.d)}; got {U.shape}.")
        self.x.value = U.ravel()
        if reanchor:
            self.anchor.value = project_to_rotations(self.differentials(U))

    def differentials(self, U: ArrayLike | None = None) -> NDArray[np.float64]:
        """Numeric differentials ``A_j``, shape (m, d, d), of ``U`` (default: the current map)."""
        U = self.U if U is None else np.asarray(U, dtype=float)
        return (self.D @ U.ravel()).reshape(self.m, self.d, self.d)

    # ----------------------------------------------------------- atoms
    @cached_property
    def sigma_max(self) -> SigmaMax:
        """``σmax(A_j)`` for every element, shape (m,); one atom shared by every term that uses it."""
        return sigma_max(self.A)

    @cached_property
    def sigma_min(self) -> SigmaMin:
        """Anchored ``σmin(A_j)`` on :attr:`anchor`, shape (m,); one atom shared by every term."""
        return sigma_min(self.A, anchor=self.anchor)

    # ------------------------------------------------------- operators
    @cached_property
    def volume_weights(self) -> NDArray[np.float64]:
        """``|t_j|`` repeated for the ``d*d`` entries of each differential, shape (m*d*d,)."""
        return np.repeat(self.volumes, self.d * self.d)

    @cached_property
    def adjacency(self) -> NDArray[np.int64]:
        """Pairs of face-adjacent elements, shape (p, 2)."""
        return face_adjacency(self.T)

    @cached_property
    def dirichlet_hessian(self) -> sp.csr_matrix:
        """``Dᵀ W D`` with ``W = diag(|t_j|)``: ``Σ_j |t_j| ||A_j||² = xᵀ H x``, shape (n*d, n*d)."""
        return (self.D.T @ sp.diags(self.volume_weights) @ self.D).tocsr()

    @cached_property
    def aaap_hessian(self) -> sp.csr_matrix:
        """``H`` with ``Σ_{i~j} (|t_i|+|t_j|) ||A_i - A_j||² = xᵀ H x``, shape (n*d, n*d)."""
        pairs = self.adjacency
        p, k = len(pairs), self.d * self.d
        rows = np.repeat(np.arange(p * k), 2)
        cols = np.stack([pairs[:, 0, None] * k + np.arange(k), pairs[:, 1, None] * k + np.arange(k)], -1).ravel()
        vals = np.tile([1.0, -1.0], p * k)
        G = sp.csr_matrix((vals, (rows, cols)), shape=(p * k, self.m * k))
        w = np.repeat(self.volumes[pairs[:, 0]] + self.volumes[pairs[:, 1]], k)
        GD = (G @ self.D).tocsr()
        return (GD.T @ sp.diags(w) @ GD).tocsr()

    def vertex_positions(self, idx: ArrayLike) -> cp.Expression:
        """Positions of vertices ``idx`` as an expression of shape (k, d)."""
        idx = np.asarray(idx, dtype=np.int64).ravel()
        cols = (idx[:, None] * self.d + np.arange(self.d)).ravel()
        return cp.reshape(self.x[cols], (idx.size, self.d), order="C")
