"""Meshes for simplicial maps: generation, I/O, validation, tetrahedralisation,
topology, and the differential operator ``D`` with ``A = (D @ U.ravel()).reshape(m, d, d)``.

Conventions: vertex positions ``V`` are ``(n, d)`` float64, elements ``T`` are
``(m, d + 1)`` int64 (triangles for ``d = 2``, tets for ``d = 3``), positively
oriented elements have ``det([v1 - v0, ..., vd - v0]) > 0``. This layer does
not import CVXPY.
"""

from singval.mesh.differentials import (
    barycentric_gradients,
    differential_operator,
    element_differentials,
    element_volumes,
    signed_volumes,
)
from singval.mesh.generate import ball, bar, cube, grid_vertices, rectangle, square
from singval.mesh.io import load, load_surface, save
from singval.mesh.mesh import Mesh
from singval.mesh.tetrahedralize import (
    cached_tetrahedralize,
    default_cache_dir,
    tetrahedralize,
)
from singval.mesh.topology import (
    SurfaceInfo,
    boundary_faces,
    boundary_vertices,
    face_adjacency,
    surface_check,
    surface_info,
    unique_edges,
)
from singval.mesh.validate import remove_unused_vertices, validate

__all__ = [
    "Mesh",
    "SurfaceInfo",
    "ball",
    "bar",
    "barycentric_gradients",
    "boundary_faces",
    "boundary_vertices",
    "cached_tetrahedralize",
    "cube",
    "default_cache_dir",
    "differential_operator",
    "element_differentials",
    "element_volumes",
    "face_adjacency",
    "grid_vertices",
    "load",
    "load_surface",
    "rectangle",
    "remove_unused_vertices",
    "save",
    "signed_volumes",
    "square",
    "surface_check",
    "surface_info",
    "tetrahedralize",
    "unique_edges",
    "validate",
]
