"""Validation and cleaning of simplicial meshes before they are used as rest meshes."""

from __future__ import annotations

import warnings

import numpy as np

from singval.errors import MeshError
from singval.mesh._arrays import (
    as_elements,
    as_vertices,
    edge_matrices,
    mean_edge_length,
)

__all__ = ["remove_unused_vertices", "validate"]


def remove_unused_vertices(V: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop vertices no element uses and renumber the elements.

    Parameters
    ----------
    V : ndarray, shape (n, d)
    T : ndarray, shape (m, k)

    Returns
    -------
    V : ndarray, shape (n', d)
    T : ndarray, shape (m, k), int64
    kept : ndarray, shape (n',), int64
        Original index of every kept vertex (``V_new = V_old[kept]``).
    """
    V = np.asarray(V)
    T = np.asarray(T, dtype=np.int64)
    used = np.zeros(len(V), dtype=bool)
    used[T.ravel()] = True
    kept = np.flatnonzero(used)
    if kept.size == len(V):
        return V, T, kept
    new_index = np.full(len(V), -1, dtype=np.int64)
    new_index[kept] = np.arange(kept.size)
    return V[kept], new_index[T], kept


def _first(mask: np.ndarray) -> tuple[int, int]:
    idx = np.flatnonzero(mask)
    return int(idx[0]), int(idx.size)


def validate(V: np.ndarray, T: np.ndarray, *, orient: bool = False, rel_tol: float = 1e-12,
             where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Check a triangle (``d = 2``) or tet (``d = 3``) mesh and return it cleaned.

    Checks, in order: array shapes and dtypes; finite coordinates; indices in
    range; no repeated vertex within an element; no degenerate element
    (``|det| <= rel_tol * h**d``, ``h`` the mean edge length); no inverted
    element (``det < 0``). Unused vertices are dropped (with a warning) and
    the elements renumbered.

    Parameters
    ----------
    V : ndarray, shape (n, d)
        Vertex positions, ``d`` = 2 or 3.
    T : ndarray, shape (m, d + 1)
        Elements, integer indices into ``V``.
    orient : bool, default False
        If every element is inverted (a consistently flipped mesh), fix it by
        swapping two vertex indices of each element instead of raising.
    rel_tol : float, default 1e-12
        Relative tolerance of the degeneracy test.
    where : str, optional
        Prefix for error messages (e.g. the file the mesh came from).

    Returns
    -------
    V : ndarray, shape (n', d), float64
    T : ndarray, shape (m, d + 1), int64
        Positively oriented elements.

    Raises
    ------
    MeshError
        On the first failed check; the message names the first offending
        element or vertex, how many there are, and how to fix it.
    """
    pre = f"{where}: " if where else ""
    try:
        V = as_vertices(V)
        T = as_elements(T, n_cols=V.shape[1] + 1, n_vertices=len(V))
    except MeshError as exc:
        raise MeshError(pre + str(exc)) from None
    n, d = V.shape
    m = len(T)
    if m == 0:
        raise MeshError(f"{pre}the mesh has no elements; T must hold at least one "
                        f"{'triangle' if d == 2 else 'tet'}.")

    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        i, c = _first(bad)
        raise MeshError(f"{pre}vertex {i} has a non-finite coordinate {V[i].tolist()} "
                        f"({c} of {n} vertices are NaN/inf); fix or remove these vertices.")

    Ts = np.sort(T, axis=1)
    bad = (Ts[:, 1:] == Ts[:, :-1]).any(axis=1)
    if bad.any():
        j, c = _first(bad)
        raise MeshError(f"{pre}element {j} = {T[j].tolist()} uses a vertex more than once "
                        f"({c} of {m} elements); remove these collapsed elements.")

    det = np.linalg.det(edge_matrices(V, T))
    tol = rel_tol * mean_edge_length(V, T) ** d
    bad = np.abs(det) <= tol
    if bad.any():
        j, c = _first(bad)
        raise MeshError(
            f"{pre}element {j} = {T[j].tolist()} is degenerate: |det| = {abs(det[j]):.3g} <= {tol:.3g} "
            f"(rel_tol {rel_tol:g} x mean edge length^{d}); {c} of {m} elements have (near-)zero "
            "volume. Remove them or remesh (e.g. singval.mesh.tetrahedralize)."
        )

    neg = det < 0
    if neg.any():
        j, c = _first(neg)
        if c == m and orient:
            T = T.copy()
            T[:, [1, 2]] = T[:, [2, 1]]
        elif c == m:
            raise MeshError(
                f"{pre}all {m} elements are inverted (negative orientation, e.g. element {j} = "
                f"{T[j].tolist()}); the mesh is consistently flipped. Pass orient=True to fix it by "
                "swapping two vertices of every element."
            )
        else:
            raise MeshError(
                f"{pre}element {j} = {T[j].tolist()} is inverted (det {det[j]:.3g} < 0); {c} of {m} "
                "elements are inverted and the others are not. Mixed orientation cannot be fixed "
                "consistently: the mesh overlaps itself or its elements are ordered inconsistently; "
                "remesh it."
            )

    V, T, kept = remove_unused_vertices(V, T)
    if kept.size < n:
        dropped = np.setdiff1d(np.arange(n), kept)
        warnings.warn(
            f"{pre}dropped {n - kept.size} unused vertices (e.g. vertex {int(dropped[0])}) and "
            "renumbered the elements.",
            stacklevel=2,
        )
    return np.ascontiguousarray(V), np.ascontiguousarray(T)
