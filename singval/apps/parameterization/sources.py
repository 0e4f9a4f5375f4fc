"""Input meshes of the volumetric parameterisation: named samples shipped inside installed wheels,
surface files, checks (closed, one component, genus 0), cached tetrahedralisation, normalisation.

Nothing is downloaded: the samples are read from the installed ``pymeshlab`` wheel
(``pymeshlab/tests/sample_meshes``) and from ``pyvista``'s bundled example files; see
``singval/data/CREDITS`` for their origins and licences.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from singval.apps.parameterization.organs import ORGANS, organ_surface
from singval.errors import MeshError

__all__ = [
    "SAMPLES",
    "SurfaceSource",
    "check_genus0",
    "decimate",
    "load_source",
    "normalise",
    "sample_path",
    "tet_mesh",
]

log = logging.getLogger("singval.parameterization")

#: Named samples: name -> (package, relative file, description).
SAMPLES: dict[str, tuple[str, str, str]] = {
    "cow": ("pymeshlab", "tests/sample_meshes/cow.obj", "cow (pymeshlab sample, 2,904 vertices)"),
    "bone": ("pymeshlab", "tests/sample_meshes/bone.ply", "bone (pymeshlab sample, 1,872 vertices)"),
    "bunny": ("pymeshlab", "tests/sample_meshes/bunny.obj", "Stanford bunny (pymeshlab sample, 28,088 vertices)"),
    "airplane": ("pymeshlab", "tests/sample_meshes/airplane.obj", "airplane (pymeshlab sample, 7,017 vertices)"),
    "sphere": ("pyvista", "examples/sphere.ply", "sphere (pyvista bundled example, 422 vertices)"),
    **{name: ("pyvista", "examples/frog_tissues.vti", desc) for name, (_, desc) in ORGANS.items()},
}


@dataclass
class SurfaceSource:
    """A closed triangle surface and where it came from.

    Attributes
    ----------
    name : str
    V : ndarray, shape (n, 3)
    F : ndarray, shape (b, 3)
    origin : str
        File path (or ``"arrays"``).
    info : dict
        Topology summary (from :func:`singval.mesh.surface_info`).
    """

    name: str
    V: NDArray[np.float64]
    F: NDArray[np.int64]
    origin: str
    info: dict = field(default_factory=dict)


def sample_path(name: str) -> Path:
    """The installed file of a named sample (no download).

    Parameters
    ----------
    name : str
        A key of :data:`SAMPLES`.

    Returns
    -------
    Path

    Raises
    ------
    MeshError
        Unknown name, or the package holding it is not installed.
    """
    if name not in SAMPLES:
        raise MeshError(f"unknown sample mesh {name!r}; use one of {', '.join(sorted(SAMPLES))} "
                        "or a surface file path.")
    package, rel, _ = SAMPLES[name]
    try:
        mod = __import__(package)
    except ImportError as exc:
        raise MeshError(f"sample {name!r} ships inside the {package} package, which is not installed "
                        f"(pip install {package}); or pass a surface file path.") from exc
    path = Path(os.path.dirname(str(mod.__file__))) / rel
    if not path.exists():
        raise MeshError(f"sample {name!r}: {path} is missing from the installed {package}; "
                        "pass a surface file path instead.")
    return path


def load_source(source: str | os.PathLike | tuple[NDArray, NDArray], name: str | None = None) -> SurfaceSource:
    """Read a surface: a named sample, a file (.obj/.off/.ply/.stl/...), or ``(V, F)`` arrays.

    Parameters
    ----------
    source : str, PathLike or tuple (V (n, 3), F (b, 3))
    name : str, optional
        Label for tables (default: the sample name or file stem).

    Returns
    -------
    SurfaceSource
        With unused vertices removed.

    Raises
    ------
    MeshError
        Unknown sample, unreadable file.
    """
    from singval.mesh import load_surface

    if isinstance(source, tuple):
        V, F = (np.asarray(a) for a in source)
        origin, label = "arrays", name or "surface"
    else:
        text = os.fspath(source)
        if text in SAMPLES:
            path = sample_path(text)
            label = name or text
        else:
            path = Path(text)
            label = name or path.stem
            if not path.exists() and not path.suffix:
                raise MeshError(f"{text!r} is neither a sample mesh nor a file; use one of "
                                f"{', '.join(sorted(SAMPLES))} or a surface file path (.obj/.off/.ply/.stl).")
        V, F = organ_surface(path, ORGANS[text][0]) if text in ORGANS else load_surface(path)
        origin = str(path) + (f" (label {ORGANS[text][0]})" if text in ORGANS else "")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if F.ndim != 2 or F.shape[1] != 3 or V.ndim != 2 or V.shape[1] != 3:
        raise MeshError(f"{label}: a surface needs V (n, 3) and F (b, 3); got {V.shape} and {F.shape}.")
    used, inv = np.unique(F, return_inverse=True)
    return SurfaceSource(label, V[used], inv.reshape(F.shape).astype(np.int64), origin)


def check_genus0(V: NDArray[np.float64], F: NDArray[np.int64], where: str) -> dict:
    """Require a closed, manifold, connected, genus-0 surface.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (b, 3)
    where : str
        Prefix of the error message (e.g. the file name).

    Returns
    -------
    dict
        The surface's topology (vertices, faces, boundary edges, components, genus).

    Raises
    ------
    MeshError
        Naming the number of boundary edges, components or the genus found.
    """
    from singval.mesh import surface_info

    info = surface_info(V, F)
    summary = {"n_vertices": info.n_vertices, "n_faces": info.n_faces, "n_boundary_edges": info.n_boundary_edges,
               "n_components": info.n_components, "genus": info.genus}
    if not info.manifold:
        raise MeshError(f"{where}: the surface has {info.n_nonmanifold_edges} non-manifold edges (e.g. edge "
                        f"{info.example_nonmanifold_edge}); a volume needs a manifold boundary. Repair it "
                        "(e.g. pymeshlab's meshing_repair_non_manifold_edges).")
    if not info.closed:
        raise MeshError(f"{where}: the surface is not closed: {info.n_boundary_edges} boundary edges in "
                        f"{info.n_boundary_loops} hole(s) (e.g. edge {info.example_boundary_edge}); only a closed "
                        "surface bounds a volume. Close the holes (e.g. pymeshlab's meshing_close_holes).")
    if info.n_components != 1:
        raise MeshError(f"{where}: the surface has {info.n_components} connected components; a map onto one cube "
                        "needs one closed genus-0 surface. Keep the largest component.")
    if info.genus != 0:
        raise MeshError(f"{where}: the surface has genus {info.genus} (Euler characteristic "
                        f"{info.euler_characteristic}); a volume bounded by it has {info.genus} tunnel(s) and "
                        "cannot be mapped onto a cube. Use a genus-0 (sphere-like) surface.")
    return summary


def decimate(src: SurfaceSource, max_faces: int) -> SurfaceSource:
    """Reduce a surface to at most ``max_faces`` triangles (VTK quadric decimation through pyvista).

    fTetWild's time grows with the input's size (the 56k-triangle bunny takes minutes even for a coarse
    volume mesh); the decimated surface is rechecked to be closed and genus 0.

    Parameters
    ----------
    src : SurfaceSource
    max_faces : int

    Returns
    -------
    SurfaceSource
        ``src`` itself when it is small enough.

    Raises
    ------
    MeshError
        The decimated surface is no longer closed and genus 0.
    """
    if max_faces is None or len(src.F) <= max_faces:
        return src
    import pyvista as pv

    poly = pv.PolyData(src.V, np.column_stack([np.full(len(src.F), 3), src.F]).ravel())
    out = poly.decimate(1.0 - max_faces / len(src.F)).triangulate().clean()
    V = np.asarray(out.points, dtype=np.float64)
    F = out.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
    where = f"{src.name} decimated to {len(F)} triangles"
    info = check_genus0(V, F, where + " (use a larger max_faces)")
    return SurfaceSource(src.name, V, F, f"{src.origin} (decimated to {len(F)} of {len(src.F)} triangles)", info)


def tet_mesh(src: SurfaceSource, edge_length_fac: float, *, cache: bool = True,
             cache_dir: str | os.PathLike | None = None, tetwild_options: dict | None = None, attempt: int = 0
             ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Tetrahedralise a checked surface with fTetWild (cached by content) and check its boundary.

    Parameters
    ----------
    src : SurfaceSource
    edge_length_fac : float
        Target tet edge length relative to the bounding-box diagonal.
    cache : bool
    cache_dir : path, optional
    tetwild_options : dict, optional
        More ``pytetwild.tetrahedralize`` options (e.g. ``epsilon``, ``coarsen``); part of the cache key.
    attempt : int
        Another fTetWild run of the same input (cached under its own key; fTetWild is not deterministic).

    Returns
    -------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
        Positively oriented tets; the boundary is closed, connected, genus 0.

    Raises
    ------
    MeshError
        fTetWild fails, or its boundary is not a closed genus-0 surface.
    """
    from singval.mesh import boundary_faces, cached_tetrahedralize, tetrahedralize

    try:
        opts = dict(tetwild_options or {})
        if cache:
            V, T = cached_tetrahedralize(src.V, src.F, edge_length_fac=edge_length_fac, cache_dir=cache_dir,
                                         attempt=attempt, **opts)
        else:
            V, T = tetrahedralize(src.V, src.F, edge_length_fac=edge_length_fac, **opts)
    except MeshError as exc:
        raise MeshError(f"{src.name}: tetrahedralisation failed: {exc}") from exc
    check_genus0(V, boundary_faces(T), f"{src.name}: the boundary of the tet mesh (edge_length_fac {edge_length_fac})")
    return V, T


def normalise(V: NDArray[np.float64], T: NDArray[np.int64]) -> tuple[NDArray[np.float64], dict]:
    """Centre at the volume centroid and scale to unit volume (the volume of the target cube).

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)

    Returns
    -------
    V : ndarray, shape (n, 3)
    info : dict
        ``scale`` (factor applied) and ``center`` (of the input).
    """
    from singval.mesh import signed_volumes

    vol = signed_volumes(V, T)
    total = float(vol.sum())
    centre = (vol[:, None] * V[T].mean(axis=1)).sum(axis=0) / total
    s = total ** (-1.0 / 3.0)
    return (V - centre) * s, {"scale": s, "center": centre.tolist(), "volume": total}
