"""Reading and writing meshes through meshio.

Volume and planar meshes: .vtu, .vtk, .msh (Gmsh), .mesh (Medit), and any
other format meshio reads. Triangle surfaces in 3D (:func:`load_surface`):
.obj, .off, .ply, .stl, and the volume formats' triangle blocks. Writing is
atomic: the file is written next to its destination under a temporary name
and then renamed over it, so an interrupted write never corrupts an earlier
result.
"""

from __future__ import annotations

import contextlib
import io
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from singval.atomic import atomic_target
from singval.errors import MeshError
from singval.mesh._arrays import as_elements, as_vertices
from singval.mesh.mesh import Mesh

__all__ = ["load", "load_surface", "save"]

PathLike = str | os.PathLike[str]
SURFACE_FORMATS = (".obj", ".off", ".ply", ".stl")
_VOLUME_CELLS = ("tetra", "tetra10", "hexahedron", "hexahedron20", "wedge", "pyramid")


def _read(path: PathLike) -> Any:  # meshio.Mesh (meshio is untyped)
    import meshio

    p = Path(path)
    if not p.exists():
        raise MeshError(f"{p}: no such file (working directory {Path.cwd()}); check the path.")
    if p.is_dir():
        raise MeshError(f"{p}: is a folder, not a mesh file.")
    out = io.StringIO()
    try:
        # meshio prints its errors and calls sys.exit on some unreadable files: capture both
        with warnings.catch_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            warnings.simplefilter("ignore")
            return meshio.read(p)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - any reader failure is a bad file
        said = " ".join(out.getvalue().split())
        detail = f"{type(exc).__name__}: {exc}" if not isinstance(exc, SystemExit) else said
        raise MeshError(
            f"{p}: could not read the mesh ({detail or 'unknown error'}). Supported formats include "
            ".vtu, .vtk, .msh, .mesh and, for surfaces, .obj, .off, .ply, .stl; check that the "
            "extension matches the content."
        ) from None


def _cell_types(m: Any) -> list[str]:
    return sorted({c.type for c in m.cells})


def load(path: PathLike) -> Mesh:
    """Read a tet mesh, or a triangle mesh lying in the plane ``z = 0``.

    Tet blocks are concatenated; other cells (e.g. boundary triangles stored
    alongside the tets) are ignored. If there are no tets, the triangles are
    used when every vertex has ``z = 0`` (a planar mesh, ``d = 2``). No
    geometric checks are made; use :func:`singval.mesh.validate`.

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    Mesh
        ``vertices`` (n, 3) with ``elements`` (m, 4), or (n, 2) with (m, 3).

    Raises
    ------
    MeshError
        Missing or unreadable file, or no usable elements (the message names
        the file and the cell types found).
    """
    m = _read(path)
    p = Path(path)
    pts = np.asarray(m.points, dtype=np.float64)
    types = _cell_types(m)
    tets = [np.asarray(c.data, dtype=np.int64) for c in m.cells if c.type == "tetra"]
    try:
        if tets:
            other = [t for t in types if t in _VOLUME_CELLS and t != "tetra"]
            if other:
                warnings.warn(f"{p}: ignored non-tet volume cells {other}; only tets are used.",
                              stacklevel=2)
            if pts.shape[1] != 3:
                raise MeshError(f"{p}: holds tets but {pts.shape[1]}-D points; tets need 3-D points.")
            return Mesh(pts, np.concatenate(tets))
        tris = [np.asarray(c.data, dtype=np.int64) for c in m.cells if c.type == "triangle"]
        if tris:
            if pts.shape[1] == 3:
                if np.abs(pts[:, 2]).max(initial=0.0) > 0:
                    raise MeshError(
                        f"{p}: holds triangles in 3-D space (z is not 0), i.e. a surface, not a "
                        "volume or planar mesh. Use singval.mesh.load_surface for surfaces, and "
                        "singval.mesh.tetrahedralize to fill a closed surface with tets."
                    )
                pts = pts[:, :2]
            return Mesh(pts, np.concatenate(tris))
    except MeshError as exc:
        msg = str(exc)
        raise MeshError(msg if msg.startswith(str(p)) else f"{p}: {msg}") from None
    raise MeshError(f"{p}: holds no tets or triangles (cell types found: {types or 'none'}); "
                    "singval needs a tet mesh or a planar triangle mesh.")


def _triangulate_cells(m: Any) -> np.ndarray:
    tris = []
    for c in m.cells:
        data = np.asarray(c.data, dtype=np.int64)
        if c.type == "triangle":
            tris.append(data)
        elif c.type == "quad" or c.type.startswith("polygon"):
            k = data.shape[1]  # fan triangulation of convex polygons
            fan = np.stack([np.zeros(k - 2, int), np.arange(1, k - 1), np.arange(2, k)], axis=1)
            tris.append(data[:, fan].reshape(-1, 3))
    return np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64)


def load_surface(path: PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle surface embedded in 3D.

    Quads and other polygons are fan-triangulated; 2-D points get ``z = 0``.

    Parameters
    ----------
    path : str or PathLike
        .obj, .off, .ply, .stl, or any meshio format holding triangles.

    Returns
    -------
    V : ndarray, shape (n, 3), float64
    F : ndarray, shape (k, 3), int64

    Raises
    ------
    MeshError
        Missing or unreadable file, or no surface polygons in it.
    """
    m = _read(path)
    p = Path(path)
    pts = np.asarray(m.points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3):
        raise MeshError(f"{p}: points have shape {pts.shape}; expected (n, 3).")
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.zeros(len(pts))])
    F = _triangulate_cells(m)
    if len(F) == 0:
        hint = (" It holds a volume mesh: use singval.mesh.load and singval.mesh.boundary_faces."
                if "tetra" in _cell_types(m) else "")
        raise MeshError(f"{p}: holds no triangles or polygons (cell types found: "
                        f"{_cell_types(m) or 'none'}).{hint}")
    try:
        F = as_elements(F, n_cols=3, n_vertices=len(pts), name="faces")
    except MeshError as exc:
        raise MeshError(f"{p}: {exc}") from None
    return pts, F


def _data_block(data: Mapping[str, np.ndarray] | None, count: int, what: str, p: Path
                ) -> dict[str, np.ndarray]:
    out = {}
    for name, arr in (data or {}).items():
        a = np.asarray(arr)
        if a.ndim == 0 or a.shape[0] != count:
            raise MeshError(f"{p}: {what} '{name}' has shape {a.shape}; its first axis must have "
                            f"length {count} (one row per {what.split()[0]}).")
        out[str(name)] = a
    return out


def save(path: PathLike, V: np.ndarray, T: np.ndarray,
         point_data: Mapping[str, np.ndarray] | None = None,
         cell_data: Mapping[str, np.ndarray] | None = None) -> Path:
    """Write a mesh atomically (temporary file in the same folder, then rename).

    Parameters
    ----------
    path : str or PathLike
        Destination; the format comes from the extension (.vtu, .vtk, .msh,
        .mesh, .obj, .off, .ply, .stl, ...). Missing parent folders are created.
    V : ndarray, shape (n, 2) or (n, 3)
        Vertex positions (2-D positions are written with ``z = 0``).
    T : ndarray, shape (m, 3) or (m, 4)
        Triangles or tets; only triangles for the surface formats.
    point_data : mapping of str to ndarray, shape (n, ...), optional
    cell_data : mapping of str to ndarray, shape (m, ...), optional
        Per-vertex / per-element arrays (kept by .vtu/.vtk; formats without
        data fields may drop them).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    MeshError
        Bad arrays, tets for a surface-only format, or a failed write (an
        earlier file at ``path`` is then left untouched).
    """
    import meshio

    p = Path(path)
    try:
        V = as_vertices(V)
        T = as_elements(T, n_cols=(3, 4), n_vertices=len(V))
    except MeshError as exc:
        raise MeshError(f"{p}: {exc}") from None
    if T.shape[1] == 4 and V.shape[1] != 3:
        raise MeshError(f"{p}: tets need 3-D vertex positions; V has shape {V.shape}.")
    if T.shape[1] == 4 and p.suffix.lower() in SURFACE_FORMATS:
        raise MeshError(f"{p}: {p.suffix} holds surfaces only, but T holds tets. Save a volume format "
                        "(.vtu, .msh, .mesh) or the boundary: save(path, V, boundary_faces(T)).")
    pts = V if V.shape[1] == 3 else np.column_stack([V, np.zeros(len(V))])
    cell_type = "tetra" if T.shape[1] == 4 else "triangle"
    pdata = _data_block(point_data, len(V), "vertex data", p)
    cdata = {k: [v] for k, v in _data_block(cell_data, len(T), "element data", p).items()}
    mesh = meshio.Mesh(pts, [(cell_type, T)], point_data=pdata, cell_data=cdata)

    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with atomic_target(p) as tmp, warnings.catch_warnings():  # the temporary name keeps the extension
            warnings.simplefilter("ignore")
            meshio.write(tmp, mesh)
    except Exception as exc:
        raise MeshError(f"{p}: could not write the mesh ({type(exc).__name__}: {exc}); the earlier "
                        "file, if any, is unchanged.") from exc
    return p
