"""The 3-D scene of a run: its deformed mesh (and the rest mesh beside it or instead), coloured by one
cell field on the range of the run's pictures (:func:`singval.viz.colors.field_color_range`: the data, and
the certified bound when it is near); for ICP the registered source at one step of the sequence and the
target surface.

One pyvista plotter serves the web page (:mod:`singval.view.page`), the exported HTML file and the
notebook view; only the surfaces are sent (a tet mesh's boundary, with the owning tets' values).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from singval.view.runfolder import RunView, field_bound
from singval.viz.colors import bound_annotation, field_color_range

__all__ = ["CMAP", "SHOW_MODES", "SceneOptions", "Surfaces", "draw", "field_range", "gradient_css", "quiet_vtk",
           "surfaces"]

CMAP = "viridis"
SHOW_MODES = ("deformed", "rest", "both")
_SOURCE_FIELD = "isometric_distortion"


@dataclass
class SceneOptions:
    """What the scene shows.

    Attributes
    ----------
    field : str or None
        Cell field colouring the mesh (None: the run's first field).
    show : str
        ``deformed``, ``rest`` or ``both`` (rest to the left of the deformed mesh).
    step : int or None
        ICP: the sequence step whose registered source is drawn (None: the last).
    target : bool
        ICP: draw the target surface.
    edges : bool
    """

    field: str | None = None
    show: str = "deformed"
    step: int | None = None
    target: bool = True
    edges: bool = False


@dataclass
class Surfaces:
    """Boundary surfaces of a run's meshes (PolyData), computed once per run."""

    deformed: Any = None
    rest: Any = None
    offset: float = 0.0


def quiet_vtk() -> None:
    """Keep VTK's stderr to errors (no 'bad X server connection' before its EGL/OSMesa fallback)."""
    from vtkmodules.vtkCommonCore import vtkLogger

    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_ERROR)


def surfaces(run: RunView) -> Surfaces:
    """The deformed and rest boundary surfaces of ``run.mesh`` (cell fields of the owning elements), with the
    x-offset that places the rest surface to the left of the deformed one."""
    if run.mesh is None:
        return Surfaces()
    try:
        surf = run.mesh.extract_surface(algorithm="dataset_surface")
    except TypeError:  # pyvista < 0.49 has one algorithm
        surf = run.mesh.extract_surface()
    for name in list(surf.point_data.keys()):
        if name != "rest":
            del surf.point_data[name]
    rest = None
    if "rest" in surf.point_data:
        rest = surf.copy()
        rest.points = np.asarray(surf.point_data["rest"], dtype=float)
    offset = 0.0
    if rest is not None:
        b, r = surf.bounds, rest.bounds
        span = max(b[1] - b[0], b[3] - b[2], b[5] - b[4], r[1] - r[0], 1e-12)
        offset = (b[0] - 0.15 * span) - r[1]
    return Surfaces(deformed=surf, rest=rest, offset=offset)


def gradient_css(n: int = 11) -> str:
    """The colour map as a CSS ``linear-gradient`` (bottom to top), for the page's colour bar."""
    from matplotlib import colormaps

    cmap = colormaps[CMAP]
    stops = [cmap(i / (n - 1)) for i in range(n)]
    body = ", ".join(f"rgb({int(255 * c[0])},{int(255 * c[1])},{int(255 * c[2])}) {100 * i / (n - 1):.0f}%"
                     for i, c in enumerate(stops))
    return f"linear-gradient(to top, {body})"


def _field(run: RunView, opts: SceneOptions) -> str | None:
    if opts.field in run.fields:
        return opts.field
    return run.fields[0] if run.fields else None


def field_range(run: RunView, name: str | None) -> tuple[float, float, float | None]:
    """``(lo, hi, bound)`` of the colour bar of field ``name`` (ICP: with the sequence's values).

    The range is :func:`singval.viz.colors.field_color_range`, the rule of the run's pictures; ``bound`` is
    the field's certified bound when it lies in the range (it is marked there), else None.
    """
    if name is None or run.mesh is None:
        return 0.0, 1.0, None
    bound = field_bound(run.result, name)
    vals = np.asarray(run.mesh.cell_data[name], dtype=float)
    if name == _SOURCE_FIELD and run.sequence_distortion is not None:
        vals = np.concatenate([vals, run.sequence_distortion.ravel()])
    lo, hi = field_color_range(name, vals, bound)
    return lo, hi, bound if bound_annotation(bound, (lo, hi)) else None


def _source_step(run: RunView, step: int | None):
    import pyvista as pv

    assert run.sequence is not None and run.source_faces is not None
    i = len(run.sequence) - 1 if step is None else int(np.clip(step, 0, len(run.sequence) - 1))
    faces = np.column_stack([np.full(len(run.source_faces), 3), run.source_faces]).ravel()
    poly = pv.PolyData(run.sequence[i], faces=faces)
    if run.sequence_distortion is not None:
        poly.cell_data[_SOURCE_FIELD] = run.sequence_distortion[i]
    return poly


def draw(plotter: Any, run: RunView, surf: Surfaces, opts: SceneOptions) -> dict:
    """Put the scene of ``run`` into ``plotter`` (actors replaced by name); returns what is shown.

    Returns
    -------
    dict
        ``field``, ``clim`` (lo, hi), ``bound``, ``actors`` (names drawn).
    """
    name = _field(run, opts)
    lo, hi, bound = field_range(run, name)
    common: dict[str, Any] = {"scalars": name, "cmap": CMAP, "clim": (lo, hi), "show_scalar_bar": False,
                              "show_edges": opts.edges, "preference": "cell"}
    drawn = []
    if run.sequence is not None:  # ICP: the volumetric map encloses the source; see through it
        common["opacity"] = 0.3
    for actor in ("deformed", "rest", "source", "target"):
        plotter.remove_actor(actor, render=False)
    if surf.deformed is not None and opts.show in ("deformed", "both"):
        plotter.add_mesh(surf.deformed, name="deformed", **common)
        drawn.append("deformed")
    if surf.rest is not None and opts.show in ("rest", "both"):
        rest = surf.rest if opts.show == "rest" else surf.rest.translate((surf.offset, 0.0, 0.0), inplace=False)
        plotter.add_mesh(rest, name="rest", **common)
        drawn.append("rest")
    if run.sequence is not None:
        src = _source_step(run, opts.step)
        kw: dict[str, Any] = dict(common, scalars=_SOURCE_FIELD, opacity=1.0) if _SOURCE_FIELD in src.cell_data \
            else {"color": "#d08c5a"}
        if name != _SOURCE_FIELD:
            kw["clim"] = field_range(run, _SOURCE_FIELD)[:2]
        plotter.add_mesh(src, name="source", **kw)
        drawn.append("source")
    if run.target is not None and opts.target:
        plotter.add_mesh(run.target, name="target", color="#b0b0b0", opacity=0.35, show_scalar_bar=False)
        drawn.append("target")
    return {"field": name, "clim": (lo, hi), "bound": bound, "actors": drawn}
