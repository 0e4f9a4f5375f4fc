"""The auxiliary tet mesh M that encloses the source surface S, and S's barycentric embedding in M.

Paper §6.2, deformation model (i) ("space warping"): every point of S is written in
barycentric coordinates of a tet of M, so the deformed surface ``Φ(S) = B U`` is a
linear function of M's vertex positions ``U``.

Two enclosures:

* ``"voxel"`` (default): the voxels of a regular grid over S's bounding box whose
  centre lies within half a voxel diagonal of S, plus the voxels they enclose
  (``scipy.ndimage.binary_fill_holes``), each split into 6 Kuhn tets
  (:func:`singval.mesh.bar`'s split, so the mesh is conforming and positively
  oriented). Fast, deterministic, needs no fTetWild, and works for open sources.
* ``"offset"``: S inflated along its vertex normals by ``offset`` × its bounding-box
  diagonal and tetrahedralised with fTetWild (:func:`singval.mesh.cached_tetrahedralize`):
  a boundary that follows S. Needs a closed S; slower (tens of seconds, cached).

Points that fall outside every tet (possible only for ``"offset"`` where fTetWild's
envelope cuts a corner) are embedded in the nearest tet with unclamped barycentric
coordinates: the embedding still reproduces them exactly at the rest map.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from singval.apps.nonrigid_icp.geometry import bbox_diagonal, closest_points, vertex_normals
from singval.errors import MeshError
from singval.mesh import bar, cached_tetrahedralize, remove_unused_vertices, validate
from singval.options import ENCLOSING

__all__ = ["EnclosingMesh", "enclosing_mesh", "Embedding", "embed"]

log = logging.getLogger("singval.icp")

EnclosingMethod = Literal["voxel", "offset"]


@dataclass
class EnclosingMesh:
    """A tet mesh enclosing a surface.

    Attributes
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4), int64
        Positively oriented tets.
    method : str
    spacing : float
        Voxel size (``"voxel"``) or target edge length (``"offset"``).
    """

    V: NDArray[np.float64]
    T: NDArray[np.int64]
    method: str
    spacing: float


def enclosing_mesh(V: ArrayLike, F: ArrayLike, *, method: EnclosingMethod = ENCLOSING.method,
                   resolution: int | None = ENCLOSING.resolution, max_tets: int = ENCLOSING.max_tets,
                   offset: float = ENCLOSING.offset, edge_length_fac: float = ENCLOSING.edge_length_fac,
                   cache_dir: str | None = None) -> EnclosingMesh:
    """A tet mesh M enclosing the triangle surface ``(V, F)``.

    Parameters
    ----------
    V : array_like, shape (n, 3)
    F : array_like, shape (k, 3)
    method : {"voxel", "offset"}
        See the module docstring.
    resolution : int, optional
        ``"voxel"``: voxels along the longest side of the bounding box (>= 2). By default the
        largest resolution (up to 64) whose mesh has at most ``max_tets`` tets: a thin bone
        gets a fine grid, a ball a coarse one (the tet count, not the resolution, sets the
        cost of every solve).
    max_tets : int
        ``"voxel"`` with ``resolution=None``: the tet budget.
    offset : float
        ``"offset"``: inflation along vertex normals, relative to the bounding-box diagonal.
    edge_length_fac : float
        ``"offset"``: fTetWild's target edge length relative to the bounding-box diagonal.
    cache_dir : str, optional
        ``"offset"``: tetrahedralisation cache folder.

    Returns
    -------
    EnclosingMesh

    Raises
    ------
    MeshError
        Bad method or resolution, or fTetWild failure.
    """
    V = np.asarray(V, dtype=float)
    F = np.asarray(F, dtype=np.int64)
    diag = bbox_diagonal(V)
    if method == "voxel":
        if resolution is None:
            return _voxel_mesh(V, F, _auto_resolution(V, F, int(max_tets)))
        if int(resolution) != resolution or resolution < 2:
            raise MeshError(f"enclosing_mesh: resolution must be an integer >= 2; got {resolution}.")
        return _voxel_mesh(V, F, int(resolution))
    if method == "offset":
        if not 0 < offset < 0.5:
            raise MeshError(f"enclosing_mesh: offset must be in (0, 0.5) (relative to the bounding-box "
                            f"diagonal); got {offset}.")
        Vi = V + offset * diag * vertex_normals(V, F)
        Vt, Tt = cached_tetrahedralize(Vi, F, edge_length_fac=edge_length_fac, check_surface=False,
                                       cache_dir=cache_dir, coarsen=True)
        return EnclosingMesh(Vt, Tt, "offset", edge_length_fac * bbox_diagonal(Vi))
    raise MeshError(f"enclosing_mesh: unknown method {method!r}; use 'voxel' or 'offset'.")


def _voxels(V: NDArray, F: NDArray, resolution: int) -> tuple[NDArray, NDArray, NDArray, float]:
    """Kept voxels (bool grid), grid counts, origin and spacing for a resolution."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    h = float((hi - lo).max()) / resolution
    # one voxel of margin on every side, so the band never touches the grid border
    counts = np.ceil((hi - lo) / h - 1e-9).astype(int) + 2
    origin = lo - 0.5 * (counts * h - (hi - lo))
    centres = np.stack(np.meshgrid(*[origin[a] + h * (np.arange(counts[a]) + 0.5) for a in range(3)],
                                   indexing="ij"), axis=-1).reshape(-1, 3)
    dist = closest_points(centres, V, F).distance
    band = (dist <= 0.5 * np.sqrt(3.0) * h * (1 + 1e-9)).reshape(tuple(counts))
    return ndimage.binary_fill_holes(band), counts, origin, h


def _auto_resolution(V: NDArray, F: NDArray, max_tets: int) -> int:
    if max_tets < 6:
        raise MeshError(f"enclosing_mesh: max_tets must be at least 6 (one voxel); got {max_tets}.")
    lo_r, hi_r = 2, 64
    if 6 * int(_voxels(V, F, lo_r)[0].sum()) > max_tets:
        return lo_r
    while hi_r - lo_r > 1:  # the tet count grows with the resolution
        mid = (lo_r + hi_r) // 2
        if 6 * int(_voxels(V, F, mid)[0].sum()) <= max_tets:
            lo_r = mid
        else:
            hi_r = mid
    return lo_r


def _voxel_mesh(V: NDArray, F: NDArray, resolution: int) -> EnclosingMesh:
    keep, counts, origin, h = _voxels(V, F, resolution)
    mesh = bar(counts[0] + 1, counts[1] + 1, counts[2] + 1, spacing=h, origin=origin.tolist())
    cells = np.flatnonzero(keep.ravel())
    T = mesh.elements.reshape(-1, 6, 4)[cells].reshape(-1, 4)
    Vm, Tm, _ = remove_unused_vertices(mesh.vertices, T)
    Vm, Tm = validate(Vm, Tm, where="enclosing_mesh (voxel)")
    log.debug("voxel enclosure: %d of %d voxels, %d tets, spacing %.4g", cells.size, keep.size, len(Tm), h)
    return EnclosingMesh(Vm, Tm, "voxel", h)


@dataclass
class Embedding:
    """Points written in barycentric coordinates of tets of M.

    Attributes
    ----------
    tets : ndarray, shape (p,), int64
        The tet of each point.
    bary : ndarray, shape (p, 4)
        Barycentric coordinates (sum 1; negative entries only for points outside M).
    B : scipy.sparse.csr_matrix, shape (p, n)
        ``points = B @ U`` for any map ``U`` (n, 3) of M.
    outside : int
        Points outside every tet (embedded by extrapolation in the nearest tet).
    """

    tets: NDArray[np.int64]
    bary: NDArray[np.float64]
    B: sp.csr_matrix
    outside: int

    def apply(self, U: ArrayLike) -> NDArray[np.float64]:
        """Embedded points under the map ``U`` (n, 3): shape (p, 3)."""
        return np.asarray(self.B @ np.asarray(U, dtype=float))

    def operator(self, d: int = 3) -> sp.csr_matrix:
        """``E = B ⊗ I_d`` with ``points.ravel() = E @ U.ravel()``, shape (p*d, n*d)."""
        return sp.kron(self.B, sp.eye(d), format="csr")


def _bary(V: NDArray, T: NDArray, tets: NDArray, P: NDArray) -> NDArray:
    X = V[T[tets]]  # (p, 4, 3)
    M = np.transpose(X[:, 1:] - X[:, :1], (0, 2, 1))  # (p, 3, 3)
    lam = np.linalg.solve(M, (P - X[:, 0])[..., None])[..., 0]
    return np.column_stack([1.0 - lam.sum(axis=1), lam])


def embed(V: ArrayLike, T: ArrayLike, P: ArrayLike, *, candidates: int = 16, tol: float = 1e-9) -> Embedding:
    """Barycentric coordinates of points ``P`` in the tet mesh ``(V, T)``.

    Parameters
    ----------
    V : array_like, shape (n, 3)
    T : array_like, shape (m, 4)
    P : array_like, shape (p, 3)
    candidates : int
        Tets tried per point (nearest centroids); a point in none of them is
        embedded in the candidate whose most negative coordinate is largest.
    tol : float
        Barycentric tolerance of the inside test.

    Returns
    -------
    Embedding
        ``Embedding.B @ V`` reproduces ``P`` (to round-off) for every point.
    """
    V = np.asarray(V, dtype=float)
    T = np.asarray(T, dtype=np.int64)
    P = np.asarray(P, dtype=float).reshape(-1, 3)
    p = len(P)
    k = min(candidates, len(T))
    tree = cKDTree(V[T].mean(axis=1))
    _, cand = tree.query(P, k=k)
    cand = cand.reshape(p, k)
    lam = _bary(V, T, cand.ravel(), np.repeat(P, k, axis=0)).reshape(p, k, 4)
    worst = lam.min(axis=2)  # >= -tol: inside
    best = np.argmax(worst, axis=1)
    tets = cand[np.arange(p), best]
    bary = lam[np.arange(p), best]
    outside = int(np.sum(worst[np.arange(p), best] < -tol))
    if outside:
        log.warning("embed: %d of %d points lie outside the enclosing mesh; embedded by extrapolation "
                    "in the nearest tet", outside, p)
    B = sp.csr_matrix((bary.ravel(), (np.repeat(np.arange(p), 4), T[tets].ravel())), shape=(p, len(V)))
    return Embedding(tets, bary, B, outside)
