"""Differentials of simplicial maps (paper eq. 13) and element volumes.

A simplicial map sends the rest vertices ``V`` to ``U``; on element ``j`` it is
affine, ``x -> A_j x + delta_j``, with

    A_j [v_j0 ... v_jd] E = [u_j0 ... u_jd] E,    E = I - 11^T / (d + 1),

which for a non-degenerate element is solved by
``A_j = [u1 - u0, ..., ud - u0] [v1 - v0, ..., vd - v0]^{-1}``.
``A_j`` is linear in ``U``; :func:`differential_operator` assembles that linear
map once as a sparse matrix ``D`` with ``A = (D @ U.ravel()).reshape(m, d, d)``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from singval.errors import MeshError
from singval.mesh._arrays import (
    as_elements,
    as_vertices,
    edge_matrices,
    mean_edge_length,
)

__all__ = [
    "barycentric_gradients",
    "differential_operator",
    "element_differentials",
    "element_volumes",
    "signed_volumes",
]


def _check(V: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    V = as_vertices(V)
    T = as_elements(T, n_cols=V.shape[1] + 1, n_vertices=len(V))
    return V, T


def signed_volumes(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Signed volumes (areas for ``d = 2``) of the elements.

    Parameters
    ----------
    V : ndarray, shape (n, d)
        Vertex positions, ``d`` = 2 or 3.
    T : ndarray, shape (m, d + 1)
        Elements (triangles or tets).

    Returns
    -------
    ndarray, shape (m,)
        ``det([v1 - v0, ..., vd - v0]) / d!``; positive for positively oriented
        elements.
    """
    V, T = _check(V, T)
    d = V.shape[1]
    return np.asarray(np.linalg.det(edge_matrices(V, T)) / math.factorial(d), dtype=float)


def element_volumes(V: np.ndarray, T: np.ndarray, normalize: bool = True) -> np.ndarray:
    """Unsigned element volumes ``|t_j|`` (areas for ``d = 2``).

    Parameters
    ----------
    V : ndarray, shape (n, d)
    T : ndarray, shape (m, d + 1)
    normalize : bool, default True
        Divide by the total so that the volumes sum to 1 (the paper's ``|t_j|``).

    Returns
    -------
    ndarray, shape (m,)
    """
    vol = np.abs(signed_volumes(V, T))
    if normalize:
        total = vol.sum()
        if not total > 0:
            raise MeshError("the mesh has zero total volume, so volumes cannot be normalised; "
                            "check it with singval.mesh.validate.")
        vol = vol / total
    return np.asarray(vol, dtype=float)


def barycentric_gradients(V: np.ndarray, T: np.ndarray, *, rel_tol: float = 1e-12) -> np.ndarray:
    """Gradients of the barycentric coordinates of every element.

    Parameters
    ----------
    V : ndarray, shape (n, d)
    T : ndarray, shape (m, d + 1)
    rel_tol : float, default 1e-12
        Elements with ``|det| <= rel_tol * h**d`` (``h`` the mean edge length)
        are treated as degenerate.

    Returns
    -------
    G : ndarray, shape (m, d + 1, d)
        ``G[j, k, b]`` is the derivative of the ``k``-th barycentric coordinate
        of element ``j`` along axis ``b``, so ``A_j = U[T[j]].T @ G[j]``.

    Raises
    ------
    MeshError
        If an element is degenerate (its differential is undefined).
    """
    V, T = _check(V, T)
    m, d = len(T), V.shape[1]
    Ve = edge_matrices(V, T)
    det = np.linalg.det(Ve)
    tol = rel_tol * mean_edge_length(V, T) ** d
    bad = np.flatnonzero(~(np.abs(det) > tol))
    if bad.size:
        j = int(bad[0])
        raise MeshError(
            f"element {j} (vertices {T[j].tolist()}) is degenerate (det {det[j]:.3g}); "
            f"{bad.size} of {m} elements have (near-)zero volume, so their differential is undefined. "
            "Run singval.mesh.validate(V, T) to locate them and remove or repair them."
        )
    Vinv = np.linalg.inv(Ve)  # (m, d, d); rows are gradients of barycentric coords 1..d
    G = np.empty((m, d + 1, d))
    G[:, 1:, :] = Vinv
    G[:, 0, :] = -Vinv.sum(axis=1)
    return G


def element_differentials(V: np.ndarray, T: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Differentials ``A_j`` of the simplicial map ``V -> U`` (dense, no operator).

    Parameters
    ----------
    V : ndarray, shape (n, d)
        Rest vertex positions.
    T : ndarray, shape (m, d + 1)
    U : ndarray, shape (n, d)
        Mapped vertex positions.

    Returns
    -------
    ndarray, shape (m, d, d)
        ``A[j] = [u1 - u0, ..., ud - u0] [v1 - v0, ..., vd - v0]^{-1}``.
    """
    V, T = _check(V, T)
    U = np.asarray(U, dtype=np.float64)
    if U.shape != V.shape:
        raise MeshError(f"U has shape {U.shape} but V has shape {V.shape}; U must hold one mapped "
                        "position per rest vertex.")
    G = barycentric_gradients(V, T)
    return np.asarray(np.einsum("jka,jkb->jab", U[T], G), dtype=float)


def differential_operator(V: np.ndarray, T: np.ndarray) -> sp.csr_matrix:
    """Sparse linear operator from vertex positions to element differentials.

    Parameters
    ----------
    V : ndarray, shape (n, d)
        Rest vertex positions, ``d`` = 2 (triangles in the plane) or 3 (tets).
    T : ndarray, shape (m, d + 1)
        Elements.

    Returns
    -------
    D : scipy.sparse.csr_matrix, shape (m * d * d, n * d)
        ``A = (D @ U.ravel()).reshape(m, d, d)`` gives every element's
        differential (row-major: row ``j*d*d + a*d + b`` is ``A[j, a, b]``,
        column ``v*d + a`` is coordinate ``a`` of vertex ``v``). Each row has
        ``d + 1`` non-zeros.

    Raises
    ------
    MeshError
        Malformed arrays or a degenerate element.
    """
    V, T = _check(V, T)
    m, d = len(T), V.shape[1]
    n = len(V)
    G = barycentric_gradients(V, T)  # (m, d+1, d)
    # Entry order (j, a, b, k): A[j, a, b] = sum_k U[T[j, k], a] * G[j, k, b].
    data = np.broadcast_to(np.swapaxes(G, 1, 2)[:, None, :, :], (m, d, d, d + 1))
    cols = T[:, None, None, :] * d + np.arange(d)[None, :, None, None]
    cols = np.broadcast_to(cols, (m, d, d, d + 1))
    nnz = m * d * d * (d + 1)
    indptr = np.arange(0, nnz + 1, d + 1, dtype=np.int64)
    D = sp.csr_matrix(
        (np.ascontiguousarray(data).ravel(), np.ascontiguousarray(cols).ravel(), indptr),
        shape=(m * d * d, n * d),
    )
    D.sort_indices()
    return D
