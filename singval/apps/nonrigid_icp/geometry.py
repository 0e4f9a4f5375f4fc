"""Triangle-surface geometry for non-rigid ICP: checks, normals, exact closest points on a mesh.

Closest points are found with ``scipy.spatial.cKDTree`` candidates (the faces around the
nearest vertices and the faces with the nearest centroids) and an exact point–triangle
projection (Ericson, *Real-Time Collision Detection*, §5.1.5) on each candidate: a numba pass
(:mod:`.closest_kernel`), or the vectorised numpy one without numba. :class:`ClosestPointIndex`
keeps the trees of one mesh for many queries (rigid ICP). This is exact whenever the closest
face is among the candidates, which holds for meshes whose triangles are not much larger than
their neighbours' (every mesh used here); :func:`closest_points` documents the knobs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from singval.apps.nonrigid_icp import closest_kernel
from singval.errors import MeshError
from singval.mesh._arrays import as_elements, as_vertices
from singval.mesh.topology import surface_info

__all__ = ["Surface", "as_surface", "check_source", "check_target", "vertex_normals", "face_normals",
           "closest_points", "ClosestPoints", "ClosestPointIndex", "boundary_edge_mask", "surface_area",
           "bbox_diagonal"]


@dataclass
class Surface:
    """A triangle surface with its used vertices only.

    Attributes
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3), int64
    kept : ndarray, shape (n,), int64
        Index of each vertex in the input array (``V = V_in[kept]``).
    """

    V: NDArray[np.float64]
    F: NDArray[np.int64]
    kept: NDArray[np.int64]


def as_surface(V: ArrayLike, F: ArrayLike, name: str = "surface") -> Surface:
    """Check shapes, finiteness and triangles, and drop unused vertices.

    Parameters
    ----------
    V : array_like, shape (n, 3)
    F : array_like, shape (k, 3)
    name : str
        Used in error messages (``"source"``, ``"target"``).

    Returns
    -------
    Surface

    Raises
    ------
    MeshError
        Empty, non-finite, out-of-range indices, repeated vertices in a triangle, or zero total area.
    """
    try:
        V = as_vertices(V, dims=(3,), name=f"{name} V")
        F = as_elements(F, n_cols=3, n_vertices=len(V), name=f"{name} F")
    except MeshError as exc:
        raise MeshError(f"{name} surface: {exc}") from None
    if len(F) == 0 or len(V) < 3:
        raise MeshError(f"{name} surface is empty ({len(V)} vertices, {len(F)} triangles); pass a triangle "
                        "mesh with at least one triangle.")
    if not np.isfinite(V).all():
        i = int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])
        raise MeshError(f"{name} surface: vertex {i} has a non-finite coordinate {V[i].tolist()}; fix or drop it.")
    Fs = np.sort(F, axis=1)
    rep = np.flatnonzero((Fs[:, 1:] == Fs[:, :-1]).any(axis=1))
    if rep.size:
        raise MeshError(f"{name} surface: triangle {int(rep[0])} = {F[rep[0]].tolist()} repeats a vertex "
                        f"({rep.size} such triangles); remove these collapsed triangles.")
    used = np.unique(F)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    V, F = np.ascontiguousarray(V[used]), np.asarray(remap[F], dtype=np.int64)
    diag = bbox_diagonal(V)
    area = surface_area(V, F)
    if not diag > 0 or not area > 1e-12 * diag**2:
        raise MeshError(f"{name} surface is degenerate: bounding-box diagonal {diag:.3g}, total area {area:.3g} "
                        "(all points coincide or lie on a line); pass a surface that encloses or spans an area.")
    return Surface(V, F, used)


def check_source(V: ArrayLike, F: ArrayLike, *, closed: bool = True) -> Surface:
    """The source surface: as :func:`as_surface`, and edge-manifold (closed unless ``closed=False``).

    Raises
    ------
    MeshError
        Non-manifold edges, or boundary edges when ``closed``; the message gives an example edge.
    """
    S = as_surface(V, F, "source")
    info = surface_info(S.V, S.F)
    if not info.manifold:
        raise MeshError(f"source surface is non-manifold: {info.n_nonmanifold_edges} edges lie in more than two "
                        f"triangles (e.g. edge {info.example_nonmanifold_edge}, indices after dropping unused "
                        "vertices). Non-rigid ICP needs a manifold source; repair it (e.g. pymeshlab "
                        "meshing_repair_non_manifold_edges) first.")
    if closed and not info.closed:
        raise MeshError(f"source surface is open ({info.n_boundary_edges} boundary edges, e.g. "
                        f"{info.example_boundary_edge}); the enclosing tet mesh needs a closed source. Close its "
                        "holes, or use enclosing='voxel', which only needs a surface.")
    return S


def check_target(V: ArrayLike, F: ArrayLike) -> Surface:
    """The target surface: as :func:`as_surface` (it may be open, noisy or partial)."""
    return as_surface(V, F, "target")


def bbox_diagonal(V: NDArray[np.float64]) -> float:
    """Length of the bounding-box diagonal of points ``V`` (n, 3)."""
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) if len(V) else 0.0


def surface_area(V: NDArray[np.float64], F: NDArray[np.int64]) -> float:
    """Total area of triangles ``F`` (k, 3) on vertices ``V`` (n, 3)."""
    return float(0.5 * np.linalg.norm(_cross(V, F), axis=1).sum())


def _cross(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


def face_normals(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Unit triangle normals, shape (k, 3) (zero for degenerate triangles)."""
    c = _cross(V, F)
    n = np.linalg.norm(c, axis=1, keepdims=True)
    return np.divide(c, n, out=np.zeros_like(c), where=n > 0)


def vertex_normals(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals, shape (n, 3)."""
    c = _cross(V, F)
    out = np.zeros_like(V)
    for k in range(3):
        np.add.at(out, F[:, k], c)
    n = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, n, out=np.zeros_like(out), where=n > 0)


def boundary_edge_mask(F: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Per triangle, which edges lie on the boundary, shape (k, 3).

    Column ``a`` is the edge opposite corner ``a`` (corners ``a+1, a+2``).
    """
    k = len(F)
    edges = np.stack([F[:, [1, 2]], F[:, [2, 0]], F[:, [0, 1]]], axis=1).reshape(-1, 2)
    key = np.sort(edges, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return (counts[inv.ravel()] == 1).reshape(k, 3)


def _vertex_faces(F: NDArray[np.int64], n: int) -> sp.csr_matrix:
    rows = F.ravel()
    cols = np.repeat(np.arange(len(F)), 3)
    return sp.csr_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(n, len(F)))


def _project_triangles(P: NDArray, A: NDArray, B: NDArray, C: NDArray) -> tuple[NDArray, NDArray]:
    """Closest points of ``P`` on triangles ``(A, B, C)`` (all (q, 3)); returns (points, barycentrics (q, 3))."""
    ab, ac, ap = B - A, C - A, P - A
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = P - B
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp_ = P - C
    d5 = np.einsum("ij,ij->i", ab, cp_)
    d6 = np.einsum("ij,ij->i", ac, cp_)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    q = len(P)
    bary = np.zeros((q, 3))
    done = np.zeros(q, dtype=bool)

    def put(mask, u, v, w):
        nonlocal done
        m = mask & ~done
        bary[m, 0], bary[m, 1], bary[m, 2] = u[m] if np.ndim(u) else u, v[m] if np.ndim(v) else v, \
            w[m] if np.ndim(w) else w
        done |= m

    one, zero = np.ones(q), np.zeros(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), one, zero, zero)                      # vertex A
        put((d3 >= 0) & (d4 <= d3), zero, one, zero)                     # vertex B
        t = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)          # edge AB
        put((d6 >= 0) & (d5 <= d6), zero, zero, one)                    # vertex C
        t = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)          # edge AC
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), zero, 1 - t, t)  # edge BC
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        put(np.ones(q, dtype=bool), 1 - v - w, v, w)                      # interior
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    pts = bary[:, :1] * A + bary[:, 1:2] * B + bary[:, 2:] * C
    return pts, bary


@dataclass
class ClosestPoints:
    """Closest points of query points on a triangle mesh.

    Attributes
    ----------
    points : ndarray, shape (q, 3)
    faces : ndarray, shape (q,), int64
        Triangle holding each closest point.
    bary : ndarray, shape (q, 3)
        Its barycentric coordinates in that triangle.
    distance : ndarray, shape (q,)
    """

    points: NDArray[np.float64]
    faces: NDArray[np.int64]
    bary: NDArray[np.float64]
    distance: NDArray[np.float64]


class ClosestPointIndex:
    """Closest points on one triangle mesh ``(V, F)``, for many queries: the search trees are built once.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3)
    k_vertices, k_faces : int
        Candidates: every triangle around the ``k_vertices`` nearest vertices and the
        ``k_faces`` triangles with the nearest centroids (``cKDTree``); each is projected exactly.
    """

    def __init__(self, V: NDArray[np.float64], F: NDArray[np.int64], *, k_vertices: int = 6,
                 k_faces: int = 6) -> None:
        self.V = np.ascontiguousarray(V, dtype=float)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        self.vtree = cKDTree(self.V)
        self.ftree = cKDTree(self.V[self.F].mean(axis=1))
        self.VF = _vertex_faces(self.F, len(self.V))
        self._vf = (self.VF.indptr.astype(np.int64), self.VF.indices.astype(np.int64))  # the kernel's CSR
        self.kv = min(k_vertices, len(self.V))
        self.kf = min(k_faces, len(self.F))

    def query(self, P: ArrayLike, *, chunk: int = 20_000, kernel: bool | None = None) -> ClosestPoints:
        """Closest points of ``P`` (q, 3) on the mesh.

        ``kernel``: the numba pass (:mod:`.closest_kernel`; None: when numba is installed) or the
        vectorised numpy one (the reference); the same candidates, projection and tie rule.
        """
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        q = len(P)
        use_kernel = closest_kernel.AVAILABLE if kernel is None else kernel
        out_pts = np.empty((q, 3))
        out_f = np.empty(q, dtype=np.int64)
        out_b = np.empty((q, 3))
        out_d = np.empty(q)
        for s in range(0, q, chunk):
            Pc = P[s:s + chunk]
            qc = len(Pc)
            _, vi = self.vtree.query(Pc, k=self.kv)
            _, fi = self.ftree.query(Pc, k=self.kf)
            vi = vi.reshape(qc, -1)
            fi = fi.reshape(qc, -1)
            if use_kernel:
                pts, fc, bc, dc = closest_kernel.nearest_on_candidates(Pc, self.V, self.F, *self._vf, vi, fi)
                out_pts[s:s + qc], out_f[s:s + qc], out_b[s:s + qc], out_d[s:s + qc] = pts, fc, bc, dc
                continue
            self._numpy_pass(Pc, vi, fi, s, out_pts, out_f, out_b, out_d)
        return ClosestPoints(out_pts, out_f, out_b, out_d)

    def _numpy_pass(self, Pc: NDArray, vi: NDArray, fi: NDArray, s: int, out_pts: NDArray, out_f: NDArray,
                    out_b: NDArray, out_d: NDArray) -> None:
        V, F = self.V, self.F
        qc = len(Pc)
        # faces around the nearest vertices: rows of VF, gathered as (query, face) pairs
        sel = self.VF[vi.ravel()].tocoo()
        q_of_row = np.repeat(np.arange(qc), vi.shape[1])
        pair_q = np.concatenate([q_of_row[sel.row], np.repeat(np.arange(qc), fi.shape[1])])
        pair_f = np.concatenate([sel.col, fi.ravel()])
        key = np.unique(pair_q * len(F) + pair_f)
        pair_q, pair_f = key // len(F), key % len(F)
        tri = V[F[pair_f]]
        pts, bary = _project_triangles(Pc[pair_q], tri[:, 0], tri[:, 1], tri[:, 2])
        d2 = np.sum((pts - Pc[pair_q]) ** 2, axis=1)
        order = np.lexsort((d2, pair_q))
        first = order[np.r_[True, pair_q[order][1:] != pair_q[order][:-1]]]
        best_q = pair_q[first]
        out_pts[s + best_q] = pts[first]
        out_f[s + best_q] = pair_f[first]
        out_b[s + best_q] = bary[first]
        out_d[s + best_q] = np.sqrt(d2[first])


def closest_points(P: ArrayLike, V: NDArray[np.float64], F: NDArray[np.int64], *, k_vertices: int = 6,
                   k_faces: int = 6, chunk: int = 20_000) -> ClosestPoints:
    """Closest points of ``P`` on the triangle mesh ``(V, F)`` (one query of a :class:`ClosestPointIndex`).

    Parameters
    ----------
    P : array_like, shape (q, 3)
        Query points.
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3)
    k_vertices, k_faces : int
        See :class:`ClosestPointIndex`.
    chunk : int
        Query points per batch (memory).

    Returns
    -------
    ClosestPoints
    """
    return ClosestPointIndex(V, F, k_vertices=k_vertices, k_faces=k_faces).query(P, chunk=chunk)
