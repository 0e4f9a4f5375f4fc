"""Off-screen PNG rendering of meshes coloured by per-element scalars (pyvista).

Headless machines: VTK >= 9.4 wheels pick a render window at run time (X,
then EGL, then OSMesa). Without a display VTK first tries X and logs a
warning; it is silenced here. The first render of a process is probed in a
subprocess, because a machine with no working OpenGL path makes VTK crash
the whole process (segfault) rather than raise; the probe turns that into a
:class:`RenderError` with a hint. Set ``SINGVAL_SKIP_RENDER_PROBE=1`` to skip it.
"""

from __future__ import annotations

import contextlib
import functools
import os
import subprocess
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from singval.atomic import atomic_target
from singval.errors import SingvalError
from singval.mesh._arrays import as_elements, as_vertices
from singval.mesh.topology import boundary_faces
from singval.viz.colors import bound_annotation, color_range

__all__ = ["RenderError", "render_mesh", "render_surfaces", "rendering_available"]

PathLike = str | os.PathLike[str]
MeshArrays = tuple[np.ndarray, np.ndarray]
_BAR_PX = 130  # width of the colour-bar column in pixels

_PROBE = """
import pyvista as pv
from vtkmodules.vtkCommonCore import vtkLogger
vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
p = pv.Plotter(off_screen=True, window_size=(64, 64))
p.add_mesh(pv.Cube())
img = p.screenshot(return_img=True)
print(p.ren_win.GetClassName(), img.shape)
p.close()
"""


class RenderError(SingvalError, RuntimeError):
    """Off-screen rendering is unavailable or failed."""


@functools.cache
def rendering_available() -> tuple[bool, str]:
    """Whether off-screen rendering works in this environment (probed once, in a subprocess).

    Returns
    -------
    ok : bool
    detail : str
        The VTK render-window class used (e.g. ``vtkEGLRenderWindow``), or the failure.
    """
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120,
                           check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"probe did not run ({exc})"
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-3:]
        return False, f"probe exited with code {r.returncode}: {' | '.join(tail)}"
    return True, r.stdout.strip()


def _require_rendering() -> None:
    if os.environ.get("SINGVAL_SKIP_RENDER_PROBE"):
        return
    ok, detail = rendering_available()
    if not ok:
        raise RenderError(
            "off-screen rendering with VTK does not work here (" + detail + "). On a headless Linux "
            "machine install Mesa's EGL (Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 "
            "libgl1-mesa-dri) or OSMesa (libosmesa6), or run under xvfb-run."
        )


@contextlib.contextmanager
def _quiet_vtk() -> Iterator[None]:
    """Silence VTK's warnings (e.g. 'bad X server connection' before its EGL fallback)."""
    from vtkmodules.vtkCommonCore import vtkLogger

    old = vtkLogger.GetCurrentVerbosityCutoff()
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)
    try:
        yield
    finally:
        vtkLogger.SetStderrVerbosity(vtkLogger.ConvertToVerbosity(int(old)))


def _surface(V: np.ndarray, T: np.ndarray, cell_scalars: np.ndarray | None, scalar_name: str):
    """PolyData of a tet mesh's boundary (scalars from the owning tets) or of a triangle mesh."""
    import pyvista as pv

    V = as_vertices(V)
    T = as_elements(T, n_cols=(3, 4), n_vertices=len(V))
    if T.shape[1] == 4:
        if V.shape[1] != 3:
            raise RenderError(f"tets need 3-D vertices; V has shape {V.shape}.")
        faces, owner = boundary_faces(T, return_elements=True)
    else:
        faces, owner = T, np.arange(len(T))
    pts = V if V.shape[1] == 3 else np.column_stack([V, np.zeros(len(V))])
    cells = np.column_stack([np.full(len(faces), 3), faces]).ravel()
    poly = pv.PolyData(pts, faces=cells)
    if cell_scalars is not None:
        s = np.asarray(cell_scalars, dtype=np.float64)
        if s.shape != (len(T),):
            raise RenderError(f"cell_scalars has shape {s.shape}; expected ({len(T)},), one value per "
                              "element of T.")
        poly.cell_data[scalar_name] = s[owner]
    return poly, V.shape[1]


def _atomic_screenshot(plotter, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_target(path, suffix=".tmp.png") as tmp:
        plotter.screenshot(str(tmp))
    return path


def _add(plotter, poly, dim: int, scalar_name: str, has_scalars: bool, clim, cmap: str,
         show_edges: bool, camera):
    kw = {"show_edges": show_edges, "edge_color": "#303030", "line_width": 0.5, "lighting": dim == 3}
    if has_scalars:
        kw.update(scalars=scalar_name, preference="cell", cmap=cmap, clim=clim, nan_color="grey",
                  show_scalar_bar=False)
    else:
        kw.update(color="lightsteelblue")
    actor = plotter.add_mesh(poly, **kw)
    if camera is None:
        camera = "xy" if dim == 2 else "iso"
    if camera == "iso":
        plotter.view_isometric()
    elif camera in ("xy", "xz", "yz", "yx", "zx", "zy"):
        getattr(plotter, f"view_{camera}")()
    else:
        plotter.camera_position = camera
    plotter.reset_camera()
    return actor


def _same_zoom(cameras: list) -> None:
    """Move each camera along its view direction to the largest camera distance."""
    dist = [np.linalg.norm(np.subtract(c.position, c.focal_point)) for c in cameras]
    far = max(dist)
    for c, d0 in zip(cameras, dist, strict=False):
        f = np.asarray(c.focal_point)
        c.position = tuple(f + (np.asarray(c.position) - f) * (far / d0))


def render_mesh(V: np.ndarray, T: np.ndarray, path: PathLike, cell_scalars: np.ndarray | None = None,
                scalar_name: str = "distortion", clim: tuple[float, float] | None = None,
                cmap: str = "viridis", title: str | None = None,
                window_size: tuple[int, int] = (1024, 768), show_edges: bool = True,
                camera: str | Sequence | None = None, bound: float | None = None,
                floor: float | None = None) -> Path:
    """Render a mesh off-screen to a PNG, coloured by per-element scalars.

    Tet meshes show their boundary surface (each boundary triangle takes the
    value of its tet); triangle meshes (planar or in 3D) are shown whole.

    Parameters
    ----------
    V : ndarray, shape (n, 2) or (n, 3)
        Vertex positions (e.g. the deformed positions ``U``).
    T : ndarray, shape (m, 3) or (m, 4)
        Triangles or tets.
    path : str or PathLike
        PNG file to write (atomically; parent folders are created).
    cell_scalars : ndarray, shape (m,), optional
        Per-element values (e.g. ``cond(A_j)``); NaN shows grey.
    scalar_name : str
        Name on the colour bar.
    clim : (float, float), optional
        Colour range; default :func:`singval.viz.colors.color_range` of every element's value (a tet
        mesh's interior too), ``bound`` and ``floor``.
    cmap : str
        Matplotlib colour map name.
    title : str, optional
    window_size : (int, int)
        Image size in pixels.
    show_edges : bool
    camera : str or camera position, optional
        ``"iso"`` (default for 3D), ``"xy"`` (default for 2D), ``"xz"``, ``"yz"``,
        or a pyvista camera position.
    bound : float, optional
        The bound the scalars are held to: marked on the colour bar when inside the range, named in
        its title otherwise.
    floor : float, optional
        Lower end of the default range (e.g. 1 for distortions).

    Returns
    -------
    Path
        The written PNG.
    """
    return render_surfaces([(V, T)], path, cell_scalars=None if cell_scalars is None else [cell_scalars],
                           scalar_name=scalar_name, clim=clim, cmap=cmap,
                           titles=None if title is None else [title], window_size=window_size,
                           show_edges=show_edges, camera=camera, bound=bound, floor=floor)


def render_surfaces(meshes: Sequence[MeshArrays], path: PathLike,
                    cell_scalars: Sequence[np.ndarray | None] | None = None,
                    scalar_name: str = "distortion", clim: tuple[float, float] | None = None,
                    cmap: str = "viridis", titles: Sequence[str] | None = None,
                    window_size: tuple[int, int] | None = None, show_edges: bool = True,
                    camera: str | Sequence | None = None, same_scale: bool = True,
                    bound: float | None = None, floor: float | None = None) -> Path:
    """Render several meshes side by side (one row) into one PNG.

    Parameters
    ----------
    meshes : sequence of (V, T)
        Each ``V`` (n_i, 2|3), ``T`` (m_i, 3|4).
    path : str or PathLike
    cell_scalars : sequence of (ndarray, shape (m_i,)) or None, optional
        Per-mesh element values; with ``clim=None`` one shared range is used
        over all meshes so the colours are comparable.
    scalar_name, cmap, show_edges, camera
        As :func:`render_mesh`.
    clim : (float, float), optional
    titles : sequence of str, optional
    window_size : (int, int), optional
        Default ``(512 * k + 130, 512)`` for ``k`` meshes (``(1024, 768)`` for one).
    same_scale : bool
        Draw every panel at the same zoom (the one that fits the largest mesh),
        each centred on its own mesh, so sizes are comparable.
    bound, floor : float, optional
        As :func:`render_mesh`.

    Returns
    -------
    Path
    """
    import pyvista as pv

    k = len(meshes)
    if k == 0:
        raise RenderError("render_surfaces needs at least one mesh.")
    scalars = list(cell_scalars) if cell_scalars is not None else [None] * k
    if len(scalars) != k or (titles is not None and len(titles) != k):
        raise RenderError(f"got {k} meshes but {len(scalars)} scalar arrays / "
                          f"{len(titles) if titles is not None else 0} titles; pass one per mesh.")
    polys = [_surface(V, T, s, scalar_name) for (V, T), s in zip(meshes, scalars, strict=False)]
    if clim is None:  # every element's value (a tet mesh's interior too): the bar's top is the data's maximum
        clim = color_range([np.asarray(s, dtype=float) for s in scalars if s is not None], bound, floor=floor)
    marks = bound_annotation(bound, clim)
    # the bound is named under the title (and ticked on the bar when it lies in the range)
    bar_title = scalar_name if bound is None else f"{scalar_name}\nbound {bound:.3g}"
    colour_bar = any(s is not None for s in scalars)
    if window_size is None:
        window_size = (1024, 768) if k == 1 else (512 * k + _BAR_PX, 512)
    # an extra narrow column (about _BAR_PX pixels) holds the colour bar
    bar_weight = _BAR_PX * k / max(window_size[0] - _BAR_PX, 1) if colour_bar else 0.0
    _require_rendering()
    with _quiet_vtk():
        cols = k + int(colour_bar)
        plotter = pv.Plotter(off_screen=True, shape=(1, cols), window_size=list(window_size),
                             border=False,
                             col_weights=[1.0] * k + [bar_weight] * int(colour_bar))
        try:
            plotter.set_background("white")
            mapper = None
            for i, ((poly, dim), s) in enumerate(zip(polys, scalars, strict=False)):
                plotter.subplot(0, i)
                actor = _add(plotter, poly, dim, scalar_name, s is not None, clim, cmap, show_edges,
                             camera)
                if s is not None:
                    mapper = actor.mapper
                if titles is not None:
                    plotter.add_text(titles[i], position="upper_edge", font_size=12, color="black")
            if same_scale and k > 1:
                _same_zoom([plotter.renderers[i].camera for i in range(k)])
            if colour_bar:
                plotter.subplot(0, k)
                if marks and mapper is not None:
                    mapper.lookup_table.annotations = marks
                bar = plotter.add_scalar_bar(title=bar_title, mapper=mapper, vertical=True, fmt="%.3g",
                                             color="black", position_x=0.05, position_y=0.12, width=0.55,
                                             height=0.75, title_font_size=14, label_font_size=12)
                if marks:
                    bar.GetAnnotationTextProperty().SetColor(0.8, 0.0, 0.0)
            return _atomic_screenshot(plotter, Path(path))
        finally:
            plotter.close()
