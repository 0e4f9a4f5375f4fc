"""Structured meshes: grids of vertices split into simplices.

3D grids are split into 6 tets per cube (the Kuhn / Freudenthal split around
the cube's main diagonal from its lowest to its highest corner). Every cube
uses the same diagonal direction, so the split is conforming: neighbouring
cubes split their shared square along the same diagonal. 2D grids are split
into 2 triangles per square along the same kind of diagonal. All elements are
positively oriented.

Vertex ``(i, j, k)`` of an ``nx x ny x nz`` grid (``i`` along x) has index
``(i * ny + j) * nz + k`` and position ``origin + spacing * (i, j, k)``; the
defaults (unit spacing, origin 1) reproduce the paper's scripts, whose grids
run over ``x = 1..nx``, ``y = 1..ny``, ``z = 1..nz``.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import permutations

import numpy as np

from singval.errors import MeshError
from singval.mesh.mesh import Mesh

__all__ = ["ball", "bar", "cube", "grid_vertices", "rectangle", "square"]


def _axis_params(counts: Sequence[int], spacing: float | Sequence[float],
                 origin: float | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    d = len(counts)
    for name, c in zip("xyz", counts, strict=False):  # 2 or 3 counts
        if int(c) != c or c < 2:
            raise MeshError(f"grid needs at least 2 vertices along every axis; got n{name} = {c}. "
                            "Pass an integer >= 2.")
    h = np.broadcast_to(np.asarray(spacing, dtype=np.float64), (d,)).copy()
    o = np.broadcast_to(np.asarray(origin, dtype=np.float64), (d,)).copy()
    if not (np.isfinite(h).all() and (h > 0).all()):
        raise MeshError(f"grid spacing must be positive and finite; got {h.tolist()}.")
    if not np.isfinite(o).all():
        raise MeshError(f"grid origin must be finite; got {o.tolist()}.")
    return h, o


def grid_vertices(counts: Sequence[int], spacing: float | Sequence[float] = 1.0,
                  origin: float | Sequence[float] = 1.0) -> np.ndarray:
    """Vertex positions of a structured grid.

    Parameters
    ----------
    counts : sequence of int, length d
        Vertices along each axis (each >= 2).
    spacing : float or sequence of float
        Grid step, per axis or for all.
    origin : float or sequence of float
        Position of vertex ``(0, ..., 0)``.

    Returns
    -------
    ndarray, shape (prod(counts), d)
        C order over the grid index (last axis fastest).
    """
    h, o = _axis_params(counts, spacing, origin)
    axes = [o[a] + h[a] * np.arange(int(c)) for a, c in enumerate(counts)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def _kuhn_tets() -> np.ndarray:
    """The 6 tets of the unit cube as corner offsets, shape (6, 4, 3), positively oriented."""
    tets = []
    for perm in permutations(range(3)):
        path = [np.zeros(3, dtype=np.int64)]
        for axis in perm:
            path.append(path[-1] + np.eye(3, dtype=np.int64)[axis])
        tet = np.array(path)
        if np.linalg.det((tet[1:] - tet[0]).T.astype(float)) < 0:
            tet[[1, 2]] = tet[[2, 1]]
        tets.append(tet)
    return np.array(tets)


_KUHN = _kuhn_tets()
_TRI = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]])  # (2, 3, 2), CCW


def _grid_simplices(counts: Sequence[int], pattern: np.ndarray) -> np.ndarray:
    """Split every grid cell into the simplices of ``pattern`` (cell-corner offsets)."""
    n = np.asarray(counts, dtype=np.int64)
    d = len(n)
    cells = np.stack(np.meshgrid(*[np.arange(c - 1) for c in n], indexing="ij"), -1).reshape(-1, d)
    corner = cells[:, None, None, :] + pattern[None]  # (cells, s, d+1, d)
    strides = np.append(np.cumprod(n[::-1])[::-1][1:], 1)
    return np.asarray((corner @ strides).reshape(-1, d + 1), dtype=np.int64)


def bar(nx: int, ny: int, nz: int, spacing: float | Sequence[float] = 1.0,
        origin: float | Sequence[float] = (1.0, 1.0, 1.0)) -> Mesh:
    """Tet mesh of a box: an ``nx x ny x nz`` vertex grid, 6 tets per grid cube.

    ``bar(30, 5, 5)`` is the paper's Figure 2 bar: vertices at ``x = 1..30``,
    ``y = 1..5``, ``z = 1..5`` (750 vertices, 2,784 tets, volume 29*4*4).

    Parameters
    ----------
    nx, ny, nz : int
        Vertices along x, y, z (each >= 2).
    spacing : float or (3,) sequence
        Grid step.
    origin : float or (3,) sequence
        Position of the first vertex.

    Returns
    -------
    Mesh
        ``vertices`` (nx*ny*nz, 3), ``elements`` (6*(nx-1)*(ny-1)*(nz-1), 4).
    """
    V = grid_vertices((nx, ny, nz), spacing, origin)
    return Mesh(V, _grid_simplices((nx, ny, nz), _KUHN))


def cube(n: int, spacing: float = 1.0, origin: float | Sequence[float] = (1.0, 1.0, 1.0)) -> Mesh:
    """Tet mesh of a cube: an ``n x n x n`` vertex grid, 6 tets per grid cube.

    ``cube(15)`` is the paper's Figure 1 cube (3,375 vertices, 16,464 tets).

    Parameters
    ----------
    n : int
        Vertices along each axis (>= 2).
    spacing : float
    origin : float or (3,) sequence

    Returns
    -------
    Mesh
        ``vertices`` (n**3, 3), ``elements`` (6*(n-1)**3, 4).
    """
    return bar(n, n, n, spacing, origin)


def rectangle(nx: int, ny: int, spacing: float | Sequence[float] = 1.0,
              origin: float | Sequence[float] = (1.0, 1.0)) -> Mesh:
    """Triangle mesh of a rectangle in the plane: 2 triangles per grid square.

    Parameters
    ----------
    nx, ny : int
        Vertices along x and y (each >= 2).
    spacing : float or (2,) sequence
    origin : float or (2,) sequence

    Returns
    -------
    Mesh
        ``vertices`` (nx*ny, 2), ``elements`` (2*(nx-1)*(ny-1), 3), counter-clockwise.
    """
    V = grid_vertices((nx, ny), spacing, origin)
    return Mesh(V, _grid_simplices((nx, ny), _TRI))


def square(n: int, spacing: float = 1.0, origin: float | Sequence[float] = (1.0, 1.0)) -> Mesh:
    """Triangle mesh of a square: an ``n x n`` vertex grid, 2 triangles per square.

    Parameters
    ----------
    n : int
    spacing : float
    origin : float or (2,) sequence

    Returns
    -------
    Mesh
        ``vertices`` (n**2, 2), ``elements`` (2*(n-1)**2, 3).
    """
    return rectangle(n, n, spacing, origin)


def ball(radius: float = 1.0, center: Sequence[float] = (0.0, 0.0, 0.0), resolution: int = 24,
         edge_length_fac: float = 0.1, cache: bool = True) -> Mesh:
    """Tet mesh of a ball, by tetrahedralising a UV sphere with fTetWild.

    Parameters
    ----------
    radius : float
    center : (3,) sequence
    resolution : int
        Theta and phi resolution of the input sphere surface.
    edge_length_fac : float
        Target tet edge length relative to the bounding-box diagonal.
    cache : bool
        Use :func:`singval.mesh.tetrahedralize.cached_tetrahedralize`.

    Returns
    -------
    Mesh
        Positively oriented tets.
    """
    import pyvista as pv

    from singval.mesh.tetrahedralize import cached_tetrahedralize, tetrahedralize

    if not radius > 0:
        raise MeshError(f"ball radius must be positive; got {radius}.")
    s = pv.Sphere(radius=radius, center=tuple(center), theta_resolution=resolution,
                  phi_resolution=resolution).triangulate().clean()
    V = np.asarray(s.points, dtype=np.float64)
    F = s.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
    Vt, Tt = (cached_tetrahedralize if cache else tetrahedralize)(V, F, edge_length_fac=edge_length_fac)
    return Mesh(Vt, Tt)
