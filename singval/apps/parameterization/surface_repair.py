"""Repair of a self-intersecting input surface before tetrahedralisation (pymeshlab).

fTetWild meshes the *union* of what a surface encloses: where two parts of a self-intersecting surface
pass through each other (pymeshlab's ``cow.obj``: 89 triangles, where the tail lies against the rump
and passes into it), that union can have a tunnel the surface has not, and the tet mesh's boundary
comes out genus 1. The repair here removes the self-intersecting triangles and a ring of their
neighbours, closes the holes left (pymeshlab's ``meshing_close_holes``) and repeats until no triangle
intersects another. It is used only after fTetWild's mesh of the input was rejected, and only when the
result is again a closed, manifold, connected genus-0 surface.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray

from singval.apps.parameterization.sources import SurfaceSource, check_genus0
from singval.apps.parameterization.sphere import triangle_areas
from singval.errors import MeshError

__all__ = ["REPAIR_ROUNDS", "repair_self_intersections", "self_intersecting_faces"]

log = logging.getLogger("singval.parameterization")

#: removal rounds before the repair gives up (the cow needs one)
REPAIR_ROUNDS = 4
#: largest hole (in boundary edges) that the repair closes
MAX_HOLE_EDGES = 1000


def _selected(V: NDArray[np.float64], F: NDArray[np.int64]):  # -> pymeshlab.MeshSet
    """A pymeshlab MeshSet of ``(V, F)`` with its self-intersecting triangles selected."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int32)))
    ms.compute_selection_by_self_intersections_per_face()
    return ms


def self_intersecting_faces(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Triangles that intersect another triangle of the same surface (pymeshlab).

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (b, 3)

    Returns
    -------
    ndarray of bool, shape (b,)
    """
    ms = _selected(V, F)  # kept alive while its mesh is read (the mesh is the set's, not a copy)
    return np.array(ms.current_mesh().face_selection_array(), dtype=bool)  # a copy: it outlives the set


def repair_self_intersections(src: SurfaceSource) -> tuple[SurfaceSource, dict] | None:
    """The surface without its self-intersections, when it has some and the repair keeps it genus 0.

    Parameters
    ----------
    src : SurfaceSource
        A closed genus-0 surface (checked).

    Returns
    -------
    (SurfaceSource, dict) or None
        The repaired surface (named ``src.name``) and what was done (``self_intersecting_faces``,
        ``rounds``, ``faces_before``, ``faces_after``, ``centroid_shift``: of the area-weighted surface
        centroid, relative to the bounding-box diagonal); None when ``src`` has no self-intersection or
        the repair did not give a closed, manifold, connected, genus-0 surface free of them.
    """
    ms = _selected(src.V, src.F)
    n_bad = int(ms.current_mesh().selected_face_number())
    if n_bad == 0:
        return None
    rounds = 0
    while ms.current_mesh().selected_face_number() and rounds < REPAIR_ROUNDS:
        rounds += 1
        ms.apply_selection_dilatation()
        ms.meshing_remove_selected_vertices_and_faces()
        ms.meshing_remove_unreferenced_vertices()
        ms.meshing_repair_non_manifold_edges()
        ms.meshing_close_holes(maxholesize=MAX_HOLE_EDGES, newfaceselected=False)
        ms.compute_selection_by_self_intersections_per_face()  # what the next round removes
    if ms.current_mesh().selected_face_number():
        log.warning("%s: self-intersections left after %d repair rounds", src.name, rounds)
        return None
    m = ms.current_mesh()
    V, F = np.array(m.vertex_matrix(), dtype=np.float64), np.array(m.face_matrix(), dtype=np.int64)  # copies
    try:
        info = check_genus0(V, F, f"{src.name} after the self-intersection repair")
    except MeshError as exc:
        log.warning("%s", exc)
        return None
    done = {"self_intersecting_faces": n_bad, "rounds": rounds, "faces_before": len(src.F), "faces_after": len(F),
            "centroid_shift": _centroid_shift(src.V, src.F, V, F)}
    log.info("%s: removed %d self-intersecting triangles (with a ring of neighbours) and closed the holes: "
             "%d -> %d triangles", src.name, n_bad, len(src.F), len(F))
    origin = f"{src.origin} (self-intersections repaired: {n_bad} triangles)"
    return SurfaceSource(src.name, V, F, origin, info), done


def _centroid_shift(V0: NDArray, F0: NDArray, V1: NDArray, F1: NDArray) -> float:
    """Shift of the area-weighted surface centroid, relative to the bounding-box diagonal (a sanity figure)."""
    def centroid(V: NDArray, F: NDArray) -> NDArray:
        a = triangle_areas(V, F)
        return (a[:, None] * V[F].mean(axis=1)).sum(axis=0) / a.sum()

    return float(np.linalg.norm(centroid(V1, F1) - centroid(V0, F0)) / np.linalg.norm(np.ptp(V0, axis=0)))
