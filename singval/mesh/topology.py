"""Combinatorics of simplicial meshes: adjacency, boundary, edges.

All functions are vectorised (sorting and run-length grouping of faces); none
loops over elements in Python. A "face" of a ``d``-simplex is one of its
``d + 1`` facets: a triangle of a tet (``d = 3``) or an edge of a triangle
(``d = 2``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import numpy as np

from singval.errors import MeshError
from singval.mesh._arrays import as_elements

__all__ = [
    "SurfaceInfo",
    "boundary_faces",
    "boundary_vertices",
    "face_adjacency",
    "surface_check",
    "surface_info",
    "unique_edges",
]

# Facets of a positively oriented simplex, ordered so that they are oriented
# outward; row k is the facet opposite vertex k.
_OUTWARD_FACETS = {
    3: np.array([[1, 2], [2, 0], [0, 1]]),  # triangle: counter-clockwise boundary
    4: np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]),  # tet: normals point out
}


def _elements(T: np.ndarray) -> np.ndarray:
    return as_elements(T, n_cols=(3, 4))


def _group_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group equal rows of ``keys`` (shape (r, k)).

    Returns ``order`` (a permutation sorting the rows), ``starts`` (start of each
    run of equal rows within ``order``) and ``counts`` (run lengths).
    """
    if len(keys) == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z, z
    order = np.lexsort(keys.T[::-1])
    s = keys[order]
    new = np.ones(len(s), dtype=bool)
    new[1:] = (s[1:] != s[:-1]).any(axis=1)
    starts = np.flatnonzero(new)
    counts = np.diff(np.append(starts, len(s)))
    return order, starts, counts


def _facets(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All facets, oriented outward, and the element each comes from.

    Returns
    -------
    faces : ndarray, shape (m * (d + 1), d)
    owner : ndarray, shape (m * (d + 1),)
    """
    loc = _OUTWARD_FACETS[T.shape[1]]
    faces = T[:, loc].reshape(-1, loc.shape[1])
    owner = np.repeat(np.arange(len(T), dtype=np.int64), loc.shape[0])
    return faces, owner


def face_adjacency(T: np.ndarray) -> np.ndarray:
    """Pairs of elements that share a face (tets) or an edge (triangles).

    Parameters
    ----------
    T : ndarray, shape (m, d + 1)
        Tets (``d = 3``) or triangles (``d = 2``).

    Returns
    -------
    ndarray, shape (p, 2), int64
        Each interior face once, as ``(i, j)`` with ``i < j``; rows sorted.

    Raises
    ------
    MeshError
        If a face is shared by more than two elements (non-manifold mesh).
    """
    T = _elements(T)
    faces, owner = _facets(T)
    order, starts, counts = _group_rows(np.sort(faces, axis=1))
    if (counts > 2).any():
        g = int(np.flatnonzero(counts > 2)[0])
        idx = order[starts[g]:starts[g] + counts[g]]
        raise MeshError(
            f"face {np.sort(faces[idx[0]]).tolist()} is shared by {counts[g]} elements "
            f"{owner[idx].tolist()} ({int((counts > 2).sum())} such faces); a simplicial mesh must be "
            "manifold (each face in at most 2 elements). Remove duplicated or overlapping elements."
        )
    two = starts[counts == 2]
    pairs = np.stack([owner[order[two]], owner[order[two + 1]]], axis=1)
    pairs.sort(axis=1)
    return pairs[np.lexsort(pairs.T[::-1])]


@overload
def boundary_faces(T: np.ndarray, *, return_elements: Literal[False] = False) -> np.ndarray: ...


@overload
def boundary_faces(T: np.ndarray, *, return_elements: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...


def boundary_faces(T: np.ndarray, *, return_elements: bool = False
                   ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Faces used by exactly one element, oriented outward.

    Parameters
    ----------
    T : ndarray, shape (m, d + 1)
        Positively oriented tets or triangles (for negatively oriented elements
        the faces come out inward).
    return_elements : bool, default False
        Also return the element each boundary face belongs to.

    Returns
    -------
    faces : ndarray, shape (b, d), int64
        Boundary triangles (``d = 3``, counter-clockwise seen from outside) or
        boundary edges (``d = 2``, counter-clockwise around the domain).
    elements : ndarray, shape (b,), int64
        Only if ``return_elements``.
    """
    T = _elements(T)
    faces, owner = _facets(T)
    order, starts, counts = _group_rows(np.sort(faces, axis=1))
    idx = order[starts[counts == 1]]
    idx.sort()
    if return_elements:
        return faces[idx], owner[idx]
    out: np.ndarray = faces[idx]
    return out


def boundary_vertices(T: np.ndarray) -> np.ndarray:
    """Indices of the vertices on the boundary.

    Parameters
    ----------
    T : ndarray, shape (m, d + 1)

    Returns
    -------
    ndarray, shape (k,), int64
        Sorted, unique vertex indices of the boundary faces.
    """
    return np.unique(boundary_faces(T))


def unique_edges(T: np.ndarray) -> np.ndarray:
    """Unique undirected edges of a simplicial mesh or triangle surface.

    Parameters
    ----------
    T : ndarray, shape (m, k)
        Elements with ``k`` = 3 (triangles) or 4 (tets).

    Returns
    -------
    ndarray, shape (e, 2), int64
        Rows ``(a, b)`` with ``a < b``, sorted.
    """
    T = _elements(T)
    a, b = np.triu_indices(T.shape[1], 1)
    E = np.sort(np.stack([T[:, a], T[:, b]], axis=-1).reshape(-1, 2), axis=1)
    return np.unique(E, axis=0) if len(E) else E


# --------------------------------------------------------------------------
# Triangle surfaces embedded in 3D
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class SurfaceInfo:
    """Topological summary of a triangle surface (see :func:`surface_info`).

    ``genus`` is the total genus over all components, from the Euler
    characteristic ``chi = V - E + F = sum_c (2 - 2 g_c - b_c)`` (``b_c`` the
    boundary loops); it is ``None`` when the surface has non-manifold edges.
    """

    n_vertices: int
    n_edges: int
    n_faces: int
    n_unused_vertices: int
    n_boundary_edges: int
    n_nonmanifold_edges: int
    n_inconsistent_edges: int
    n_components: int
    n_boundary_loops: int
    euler_characteristic: int
    genus: int | None
    example_boundary_edge: tuple[int, int] | None = None
    example_nonmanifold_edge: tuple[int, int] | None = None
    example_inconsistent_edge: tuple[int, int] | None = None

    @property
    def closed(self) -> bool:
        """No boundary edges."""
        return self.n_boundary_edges == 0

    @property
    def manifold(self) -> bool:
        """Every edge in at most two faces."""
        return self.n_nonmanifold_edges == 0

    @property
    def oriented(self) -> bool:
        """Neighbouring faces traverse their shared edge in opposite directions."""
        return self.n_inconsistent_edges == 0

    def describe(self) -> str:
        """One-line human-readable summary."""
        kind = "closed" if self.closed else f"open ({self.n_boundary_edges} boundary edges, " \
                                               f"{self.n_boundary_loops} boundary loops)"
        parts = [
            f"{kind} {'manifold' if self.manifold else 'non-manifold'} surface",
            f"{self.n_vertices} vertices, {self.n_edges} edges, {self.n_faces} faces",
            f"{self.n_components} component(s)",
            f"Euler characteristic {self.euler_characteristic}",
        ]
        if not self.manifold:
            parts.append(f"{self.n_nonmanifold_edges} non-manifold edges")
        if not self.oriented:
            parts.append(f"{self.n_inconsistent_edges} inconsistently oriented edges")
        parts.append("genus undefined" if self.genus is None else f"genus {self.genus}")
        return ", ".join(parts)


def surface_info(V: np.ndarray, F: np.ndarray) -> SurfaceInfo:
    """Topology of a triangle surface: boundary, manifoldness, components, genus.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
        Vertex positions (only their number is used).
    F : ndarray, shape (k, 3)
        Triangles.

    Returns
    -------
    SurfaceInfo

    Raises
    ------
    MeshError
        Malformed arrays or a triangle with a repeated vertex.
    """
    n = len(np.asarray(V))
    F = as_elements(F, n_cols=3, n_vertices=n, name="F")
    Fs = np.sort(F, axis=1)
    rep = np.flatnonzero((Fs[:, 1:] == Fs[:, :-1]).any(axis=1))
    if rep.size:
        raise MeshError(f"face {int(rep[0])} = {F[rep[0]].tolist()} repeats a vertex "
                        f"({rep.size} such faces); remove these degenerate triangles.")
    half = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # directed half-edges
    keys = np.sort(half, axis=1)
    forward = half[:, 0] < half[:, 1]
    order, starts, counts = _group_rows(keys)
    edges = keys[order[starts]]
    n_e, n_f = len(edges), len(F)
    used = np.unique(F)
    n_v = int(used.size)

    bnd = counts == 1
    nonman = counts > 2
    two = starts[counts == 2]
    inconsistent = forward[order[two]] == forward[order[two + 1]]

    def example(mask_edges: np.ndarray) -> tuple[int, int] | None:
        return (int(mask_edges[0][0]), int(mask_edges[0][1])) if len(mask_edges) else None

    # Components over the used vertices, via the edge graph.
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    def n_components(e: np.ndarray) -> int:
        if len(e) == 0:
            return 0
        verts, inv = np.unique(e, return_inverse=True)
        inv = inv.reshape(-1, 2)
        g = coo_matrix((np.ones(len(inv)), (inv[:, 0], inv[:, 1])), shape=(len(verts),) * 2)
        return int(connected_components(g, directed=False)[0])

    n_comp = n_components(edges)
    n_loops = n_components(edges[bnd])
    chi = n_v - n_e + n_f
    genus = None
    if not nonman.any():
        twice = 2 * n_comp - chi - n_loops
        genus = twice // 2 if twice % 2 == 0 else None  # odd: non-orientable or odd boundary
    return SurfaceInfo(
        n_vertices=n_v, n_edges=n_e, n_faces=n_f, n_unused_vertices=n - n_v,
        n_boundary_edges=int(bnd.sum()), n_nonmanifold_edges=int(nonman.sum()),
        n_inconsistent_edges=int(inconsistent.sum()), n_components=n_comp,
        n_boundary_loops=n_loops, euler_characteristic=int(chi), genus=genus,
        example_boundary_edge=example(edges[bnd]),
        example_nonmanifold_edge=example(edges[nonman]),
        example_inconsistent_edge=example(keys[order[two[inconsistent]]]),
    )


def surface_check(V: np.ndarray, F: np.ndarray, *, closed: bool = True, manifold: bool = True,
                  oriented: bool = False, genus: int | None = None, where: str = "") -> SurfaceInfo:
    """Check a triangle surface and return its :class:`SurfaceInfo`.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3)
    closed, manifold, oriented : bool
        Require no boundary edges / no edge in more than two faces / consistent
        face orientation.
    genus : int, optional
        Require this total genus.
    where : str, optional
        Prefix for error messages (e.g. the file name).

    Returns
    -------
    SurfaceInfo

    Raises
    ------
    MeshError
        If a requirement fails; the message gives the counts, an example edge
        and a summary of the surface.
    """
    info = surface_info(V, F)
    pre = f"{where}: " if where else ""
    problems = []
    if manifold and not info.manifold:
        problems.append(f"{info.n_nonmanifold_edges} non-manifold edges (in more than two faces), "
                        f"e.g. edge {info.example_nonmanifold_edge}")
    if closed and not info.closed:
        problems.append(f"it is not closed: {info.n_boundary_edges} boundary edges in "
                        f"{info.n_boundary_loops} loop(s), e.g. edge {info.example_boundary_edge}")
    if oriented and not info.oriented:
        problems.append(f"{info.n_inconsistent_edges} edges where neighbouring faces have opposite "
                        f"orientations, e.g. edge {info.example_inconsistent_edge}")
    if genus is not None and info.genus != genus:
        problems.append(f"genus {info.genus} found, {genus} required")
    if problems:
        raise MeshError(
            f"{pre}the surface fails the check: " + "; ".join(problems)
            + f". Surface: {info.describe()}. Repair it (e.g. close holes, remove duplicated faces "
            "with pymeshlab or MeshFix) before using it."
        )
    return info
