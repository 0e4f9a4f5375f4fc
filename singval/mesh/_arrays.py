"""Structural checks shared by the mesh functions (shapes, dtypes, index range).

These are the cheap checks every function runs on its inputs; the full
geometric checks (degenerate, inverted elements, unused vertices) live in
:mod:`singval.mesh.validate`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from singval.errors import MeshError


def as_vertices(V: ArrayLike, *, dims: tuple[int, ...] = (2, 3), name: str = "V") -> np.ndarray:
    """Return ``V`` as a C-contiguous ``(n, d)`` float64 array, ``d`` in ``dims``.

    Raises
    ------
    MeshError
        If ``V`` is not numeric or not two-dimensional with ``d`` in ``dims``.
    """
    try:
        arr = np.asarray(V)
    except Exception as exc:  # ragged lists and the like
        raise MeshError(f"{name} could not be read as an array ({exc}); pass an (n, d) array of floats.") from exc
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise MeshError(f"{name} has dtype {arr.dtype}; vertex positions must be an (n, d) array of floats.")
    if arr.ndim != 2 or arr.shape[1] not in dims:
        raise MeshError(
            f"{name} has shape {arr.shape}; expected (n, d) vertex positions with d in {dims} "
            "(one row per vertex)."
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_elements(T: ArrayLike, *, n_cols: int | tuple[int, ...], n_vertices: int | None = None,
                name: str = "T") -> np.ndarray:
    """Return ``T`` as a C-contiguous ``(m, k)`` int64 array, ``k`` in ``n_cols``.

    Parameters
    ----------
    T : array_like, shape (m, k)
        Vertex indices of each element (row).
    n_cols : int or tuple of int
        Allowed numbers of columns (``d + 1`` for simplices of dimension ``d``).
    n_vertices : int, optional
        When given, indices must lie in ``[0, n_vertices)``.

    Raises
    ------
    MeshError
        Wrong shape, non-integer dtype, or an index out of range (the message
        names the first offending element and how many there are).
    """
    cols = (n_cols,) if isinstance(n_cols, int) else tuple(n_cols)
    arr = np.asarray(T)
    if arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer):
        hint = ""
        if arr.dtype.kind == "f":
            hint = " If the values are whole numbers (e.g. read from a text file), pass T.astype(np.int64)."
        raise MeshError(f"{name} has dtype {arr.dtype}; element indices must be integers.{hint}")
    if arr.ndim != 2 or arr.shape[1] not in cols:
        want = " or ".join(str(c) for c in cols)
        raise MeshError(
            f"{name} has shape {arr.shape}; expected (m, {want}) vertex indices, one row per element."
        )
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if n_vertices is not None and arr.size:
        bad = (arr < 0) | (arr >= n_vertices)
        if bad.any():
            rows = np.flatnonzero(bad.any(axis=1))
            j = int(rows[0])
            raise MeshError(
                f"{name}: element {j} = {arr[j].tolist()} has a vertex index outside [0, {n_vertices}) "
                f"({rows.size} element(s) affected); indices are 0-based row numbers of V "
                "(subtract 1 from 1-based MATLAB/medit indices)."
            )
    return arr


def edge_matrices(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Edge matrices ``[v1 - v0, ..., vd - v0]`` (as columns) of every element.

    Parameters
    ----------
    V : ndarray, shape (n, d)
    T : ndarray, shape (m, d + 1)

    Returns
    -------
    ndarray, shape (m, d, d)
        ``E[j, :, k] = V[T[j, k + 1]] - V[T[j, 0]]``.
    """
    P = V[T]  # (m, d+1, d)
    return np.swapaxes(P[:, 1:, :] - P[:, :1, :], 1, 2)


def mean_edge_length(V: np.ndarray, T: np.ndarray) -> float:
    """Mean length of the element edges, counted once per element.

    Parameters
    ----------
    V : ndarray, shape (n, d)
    T : ndarray, shape (m, k)

    Returns
    -------
    float
    """
    k = T.shape[1]
    a, b = np.triu_indices(k, 1)
    P = V[T]
    return float(np.linalg.norm(P[:, a, :] - P[:, b, :], axis=-1).mean()) if len(T) else 0.0
