"""The boundary of a tet mesh onto the cube ``[-1/2, 1/2]³``, cut exactly along the cube's edges.

The sphere image of the boundary (:mod:`.sphere`) is cut along the preimages of the 12 cube edges
(great-circle arcs, where two coordinates have equal magnitude): every boundary edge that crosses
one is split at the crossing (or, when the crossing is close to an endpoint, that endpoint's image
is moved onto the arc), and the triangle holding a cube-corner direction is split at it. Then every
boundary triangle lies in one cube face (``f = 2·axis + (0 for +, 1 for -)``), every seam vertex lies
exactly on its cube edge, and the 8 corner vertices exactly at the corners: the cube positions are
the tangent-adjusted radial map of the sphere images, with no snapping. Splits are made in the tet
mesh (the rest positions of new vertices interpolate the rest surface at the same parameters).

Then (:mod:`.refine`) the stars of seam edges are re-triangulated and flat interior simplices split.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from singval.apps.parameterization.cube_cut import _cut_edges, _insert_corners
from singval.apps.parameterization.cube_faces import _POP, FACE_NAMES, face_masks, face_normals, sphere_to_cube
from singval.apps.parameterization.refine import refine_flat_simplices, restar_seam_edges
from singval.errors import MeshError

__all__ = ["FACE_NAMES", "CubeBoundary", "build_cube_boundary", "face_masks", "face_normals", "sphere_to_cube"]

log = logging.getLogger("singval.parameterization")

#: Crossings of a cube edge closer than this edge fraction to an endpoint move the endpoint instead of splitting
#: (a split that close leaves slivers); 0.3, not 0.15, by measurement (docs/architecture.md, starting maps).
LAYOUT_SNAP = 0.3


@dataclass
class CubeBoundary:
    """Where each boundary vertex goes on the cube.

    Attributes
    ----------
    faces : ndarray, shape (b, 3)
        Boundary triangles (outward).
    labels : ndarray, shape (b,)
        Cube face of each triangle (:data:`FACE_NAMES` index).
    mask : ndarray, shape (n,)
        Bit ``f`` set when the vertex lies on face ``f`` (0 for interior vertices).
    positions : ndarray, shape (n, 3)
        Cube positions of the boundary vertices; rows of interior vertices are 0.
    corners : ndarray, shape (8,)
        The corner vertices.
    stats : dict
        Layout statistics.
    sphere : ndarray, shape (n, 3)
        Sphere images of the boundary vertices (rows of interior vertices are 0).
    """

    faces: NDArray[np.int64]
    labels: NDArray[np.int64]
    mask: NDArray[np.int64]
    positions: NDArray[np.float64]
    corners: NDArray[np.int64]
    stats: dict
    sphere: NDArray[np.float64]

    def constraints(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """The fixed coordinates ``(vertices, axes, values)``, each shape (c,): one per (vertex, face)."""
        verts, axes, vals = [], [], []
        for f in range(6):
            v = np.flatnonzero(self.mask >> f & 1)
            verts.append(v)
            axes.append(np.full(v.size, f // 2))
            vals.append(np.full(v.size, 0.5 if f % 2 == 0 else -0.5))
        return (np.concatenate(verts).astype(np.int64), np.concatenate(axes).astype(np.int64),
                np.concatenate(vals))

    def with_vertices(self, n: int) -> CubeBoundary:
        """The same boundary for a mesh refined to ``n`` vertices (new vertices are interior)."""
        def pad(a, shape):
            out = np.zeros(shape, dtype=a.dtype)
            out[: len(a)] = a
            return out
        return CubeBoundary(self.faces, self.labels, pad(self.mask, n), pad(self.positions, (n, 3)), self.corners,
                            self.stats, pad(self.sphere, (n, 3)))


def _seam_path(F: NDArray[np.int64], labels: NDArray[np.int64], mask: NDArray[np.int64], f: int, g: int
               ) -> NDArray[np.int64]:
    """Vertices of the seam between faces f and g, ordered from one corner to the other."""
    half = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    lab = np.repeat(labels, 3)
    key = np.sort(half, axis=1)
    sel = (lab == f) | (lab == g)
    key, lab = key[sel], lab[sel]
    order = np.lexsort(key.T[::-1])
    key, lab = key[order], lab[order]
    pair = np.flatnonzero((key[1:] == key[:-1]).all(axis=1) & (lab[1:] != lab[:-1]))
    E = key[pair]
    nbr: dict[int, list[int]] = {}
    for a, b in E.tolist():
        nbr.setdefault(a, []).append(b)
        nbr.setdefault(b, []).append(a)
    ends = [v for v, nb in nbr.items() if len(nb) == 1]
    if len(E) == 0 or len(ends) != 2 or any(len(nb) > 2 for nb in nbr.values()):
        raise MeshError(f"the seam between cube faces {FACE_NAMES[f]} and {FACE_NAMES[g]} is not a simple path from "
                        "corner to corner; the sphere image is folded. Tetrahedralise with a smaller edge_length_fac.")
    path, prev = [ends[0]], -1
    while len(path) < len(nbr):
        nxt = [v for v in nbr[path[-1]] if v != prev]
        prev = path[-1]
        path.append(nxt[0])
    return np.asarray(path, dtype=np.int64)


def _inverted_on_cube(F: NDArray[np.int64], labels: NDArray[np.int64], P: NDArray[np.float64]) -> int:
    nrm = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    return int(np.sum(np.einsum("ij,ij->i", nrm, face_normals()[labels]) <= 0))


def _mean_value_2d(P2: NDArray[np.float64], F: NDArray[np.int64], n: int):
    """Row-normalised 2-D mean-value weights of the layout ``P2`` (n, 2), clipped positive (n, n sparse)."""
    import scipy.sparse as sp

    rows, cols, vals = [], [], []
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        i, j, k = F[:, a], F[:, b], F[:, c]
        e1, e2 = P2[j] - P2[i], P2[k] - P2[i]
        l1, l2 = np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)
        ang = np.arctan2(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0], np.einsum("ij,ij->i", e1, e2))
        t = np.tan(0.5 * np.clip(ang, -np.pi + 1e-9, np.pi - 1e-9))  # negative where inverted
        rows += [i, i]
        cols += [j, k]
        vals += [t / np.maximum(l1, 1e-300), t / np.maximum(l2, 1e-300)]
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    W.sum_duplicates()
    W = W.tocoo()
    rowsum = np.bincount(W.row, weights=np.abs(W.data), minlength=n)
    cnt = np.maximum(np.bincount(W.row, minlength=n), 1)
    W = sp.csr_matrix((np.maximum(W.data, 1e-3 * rowsum[W.row] / cnt[W.row]), (W.row, W.col)), shape=(n, n))
    s = np.asarray(W.sum(axis=1)).ravel()
    s[s == 0] = 1.0
    return sp.diags(1.0 / s) @ W


def _untangle_faces(F: NDArray[np.int64], labels: NDArray[np.int64], mask: NDArray[np.int64],
                    P: NDArray[np.float64]) -> NDArray[np.float64]:
    """Re-lay the face-interior vertices of each face by a Tutte solve (positive weights, convex square:
    an embedding, Floater) whose weights are the mean-value coordinates of ``P`` (n, 3) itself."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    P = P.copy()
    n = len(P)
    for f in range(6):
        tris = F[labels == f]
        ax = [a for a in range(3) if a != f // 2]
        sign = 1.0 if (f % 2 == 0) == (f // 2 != 1) else -1.0  # (ax0, ax1) counter-clockwise from outside?
        inner = np.unique(tris)
        inner = inner[mask[inner] == (1 << f)]
        if inner.size == 0:
            continue
        L = (sp.eye(n, format="csr") - _mean_value_2d(P[:, ax] * [1.0, sign], tris, n)).tocsr()
        fixed = np.setdiff1d(np.unique(tris), inner)
        sol = spla.splu(L[inner][:, inner].tocsc()).solve(-(L[inner][:, fixed] @ P[fixed][:, ax]))
        P[inner[:, None], np.asarray(ax)[None, :]] = sol
    return P


def build_cube_boundary(V: NDArray[np.float64], T: NDArray[np.int64], S: NDArray[np.float64], *,
                        snap: float = LAYOUT_SNAP) -> tuple[NDArray[np.float64], NDArray[np.int64], CubeBoundary]:
    """Lay the boundary of a tet mesh on the cube (module docstring) and refine the mesh for it.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
        Positively oriented tets whose boundary is a closed genus-0 surface.
    S : ndarray, shape (n, 3)
        Sphere images of the boundary vertices, a valid embedding (rows of interior vertices ignored).
    snap : float
        A crossing closer than this (edge fraction) to an endpoint moves that endpoint instead of
        splitting the edge (avoids slivers).

    Returns
    -------
    V : ndarray, shape (n', 3)
    T : ndarray, shape (m', 4)
        The refined mesh (boundary cuts, re-triangulated seam stars, split flat simplices).
    boundary : CubeBoundary

    Raises
    ------
    MeshError
        The sphere image is too coarse or folded for a cube layout.
    """
    from singval.apps.parameterization.sphere import flipped_on_sphere
    from singval.mesh import boundary_faces

    S = np.array(S, dtype=float)
    bverts = np.unique(boundary_faces(T))
    mask = np.zeros(len(V), dtype=np.int64)
    mask[bverts] = face_masks(S[bverts])
    stats = {"split_boundary_edges": 0, "snapped": 0, "corner_splits": 0, "corner_snaps": 0}
    V, T, S, mask = _cut_edges(V, T, S, mask, snap, stats)
    V, T, S, mask = _insert_corners(V, T, S, mask, stats)
    F = boundary_faces(T)
    common = mask[F[:, 0]] & mask[F[:, 1]] & mask[F[:, 2]]
    if np.any(_POP[common] != 1):
        bad = int(np.sum(_POP[common] != 1))
        raise MeshError(f"{bad} boundary triangles do not lie in exactly one cube face after cutting (flat on a cube "
                        "edge or spanning faces); tetrahedralise with a smaller edge_length_fac.")
    labels = np.argmax((common[:, None] >> np.arange(6)) & 1, axis=1).astype(np.int64)
    flipped = flipped_on_sphere(S, F)
    n = len(V)
    bverts = np.unique(F)
    corners = bverts[_POP[mask[bverts]] == 3]
    if corners.size != 8 or np.unique(mask[corners]).size != 8:
        raise MeshError(f"the cube layout has {corners.size} corner vertices instead of one per corner; the sphere "
                        "image is folded. Tetrahedralise with a smaller edge_length_fac.")
    for f in range(6):
        for g in range(f + 1, 6):
            if f // 2 != g // 2:
                _seam_path(F, labels, mask, f, g)
    P = np.zeros((n, 3))
    P[bverts] = sphere_to_cube(S[bverts])
    for f in range(6):
        v = np.flatnonzero(mask >> f & 1)
        P[v, f // 2] = 0.5 if f % 2 == 0 else -0.5  # exact (the map puts them there up to rounding)
    inverted = _inverted_on_cube(F, labels, P)
    stats["untangled_triangles"] = inverted
    if inverted:
        # large triangles bent by the (nonlinear) sphere -> cube map: re-lay each face by a Tutte solve whose
        # weights reproduce P where it is valid (seams keep their exact, monotone positions)
        P = _untangle_faces(F, labels, mask, P)
        inverted = _inverted_on_cube(F, labels, P)
    if inverted or flipped:
        raise MeshError(f"the boundary layout on the cube has {inverted} inverted triangles ({flipped} on the sphere); "
                        "tetrahedralise with a smaller edge_length_fac.")
    stats["n_edge_vertices"] = int(np.sum(_POP[mask] == 2))
    stats["n_face_vertices"] = int(np.sum(_POP[mask] == 1))
    stats["n_boundary_vertices_after_cut"] = int(bverts.size)
    half = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.sort(half, axis=1)
    lab = np.repeat(labels, 3)
    order = np.lexsort(key.T[::-1])
    key, lab = key[order], lab[order]
    seams = key[0::2][lab[0::2] != lab[1::2]]
    V, T, n_star = restar_seam_edges(V, T, seams)
    stats["restarred_seam_edges"] = n_star
    V, T, ref = refine_flat_simplices(V, T, mask)
    stats.update(ref)
    Sb = np.zeros((n, 3))
    Sb[bverts] = S[bverts]
    cb = CubeBoundary(F, labels, mask, P, np.sort(corners), stats, Sb).with_vertices(len(V))
    return V, T, cb
