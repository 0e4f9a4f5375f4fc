"""``sv.show(result_or_folder)``: the run's scene inline in Jupyter (pyvista's trame backend), or a static
PNG where no notebook front end is attached (a plain Python session, a notebook executed headless).

The inline view is pyvista's trame backend in its ``client`` mode (vtk.js draws in the notebook's page, as in
``singval view``)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from singval.view.errors import ViewError
from singval.view.runfolder import RunView
from singval.view.scene import SceneOptions

__all__ = ["BACKEND_ENV", "run_view_of", "show"]

#: Environment variable forcing the backend of :func:`show` (``trame`` or ``static``).
BACKEND_ENV = "SINGVAL_SHOW_BACKEND"


def _pad3(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    return X if X.shape[1] == 3 else np.column_stack([X, np.zeros(len(X))])


def _from_map_result(res: Any) -> RunView:
    """A :class:`RunView` of an in-memory map result (``V``, ``T``, ``U``, ``certificate`` with per-element arrays)."""
    import pyvista as pv

    V, T, U = np.asarray(res.V), np.asarray(res.T, dtype=np.int64), np.asarray(res.U)
    cell_type = pv.CellType.TETRA if T.shape[1] == 4 else pv.CellType.TRIANGLE
    cells = np.column_stack([np.full(len(T), T.shape[1]), T]).ravel()
    grid = pv.UnstructuredGrid(cells, np.full(len(T), cell_type, dtype=np.uint8), _pad3(U))
    grid.point_data["rest"] = _pad3(V)
    cert = res.certificate
    fields = {k: getattr(cert, k, None) for k in ("distortion", "sigma_max", "sigma_min", "det")}
    fields.update({k: v for k, v in (getattr(res, "per_element", None) or {}).items() if k not in fields})
    for k, v in fields.items():
        if v is not None and np.shape(v)[:1] == (len(T),):
            grid.cell_data[k] = np.asarray(v, dtype=float)
    bounds = dict(getattr(cert, "bounds", {}) or {})
    result = {"name": "result", "app": "in-memory", "status": getattr(res, "status", "?"),
              "certificate": {"bounds": bounds, "max_distortion": float(np.max(cert.distortion)),
                              "flips": int(getattr(cert, "flips", 0))},
              "solver": {"name": getattr(res, "solver", None)}, "objective": getattr(res, "objective", None)}
    from singval.view.runfolder import _ordered_fields

    return RunView(path=Path("."), result=result, mesh=grid, fields=_ordered_fields(list(grid.cell_data.keys())))


def run_view_of(obj: Any) -> RunView:
    """A :class:`RunView` of a run folder path or an in-memory map result (``MapResult``)."""
    if isinstance(obj, RunView):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        from singval.view.runfolder import load_run

        return load_run(Path(obj))
    if all(hasattr(obj, a) for a in ("V", "T", "U", "certificate")):
        return _from_map_result(obj)
    raise ViewError(f"show() takes a run folder or a map result (with V, T, U and a certificate); got "
                    f"{type(obj).__name__}. For a sv.solve() Result, show the mesh map you built it from.")


@contextlib.contextmanager
def _without_vtk_wasm() -> Iterator[None]:
    """Hide trame-vtklocal from pyvista's Jupyter backend: enabling it downloads VTK's WebAssembly build from
    the internet at run time, and the vtk.js view used here does not need it."""
    name = "trame.widgets.vtklocal"
    had, saved = name in sys.modules, sys.modules.get(name)
    sys.modules[name] = None  # type: ignore[assignment]  # import -> ImportError, which pyvista skips
    try:
        yield
    finally:
        if had:
            sys.modules[name] = saved  # type: ignore[assignment]
        else:
            sys.modules.pop(name, None)


def _in_notebook() -> bool:
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    ip = get_ipython()
    return ip is not None and hasattr(ip, "kernel")


def show(obj: Any, *, field: str | None = None, show: str = "deformed", backend: str | None = None,
         window_size: tuple[int, int] = (900, 600)) -> Any:
    """Show a run's scene: inline and interactive in Jupyter, a static PNG elsewhere.

    Parameters
    ----------
    obj : path or MapResult
        A run folder (from ``singval run``) or an app's map result.
    field : str, optional
        Cell field to colour by (default: the first, usually ``distortion``).
    show : str
        ``deformed``, ``rest`` or ``both``.
    backend : str, optional
        ``trame`` (interactive widget), ``static`` (PNG) or None: ``trame`` inside a Jupyter kernel, else
        ``static``; the environment variable ``SINGVAL_SHOW_BACKEND`` overrides the automatic choice.
    window_size : (int, int)

    Returns
    -------
    object
        The notebook widget (trame), or an ``IPython.display.Image`` of the PNG (static; the PNG's path
        when IPython is not installed).
    """
    from singval.view.export import scene_plotter
    from singval.view.server import require_view_packages

    run = run_view_of(obj)
    backend = backend or os.environ.get(BACKEND_ENV) or ("trame" if _in_notebook() else "static")
    if backend not in ("trame", "static"):
        raise ViewError(f"backend={backend!r}: use 'trame' or 'static'.")
    if field is not None and field not in run.fields:
        raise ViewError(f"field={field!r}: the run has the cell fields {', '.join(run.fields) or 'none'}.")
    if backend == "trame":
        require_view_packages()
    pl, _ = scene_plotter(run, SceneOptions(field=field, show=show), window_size=window_size)
    if backend == "trame":
        with _without_vtk_wasm():
            return pl.show(jupyter_backend="client", return_viewer=True)
    fd, name = tempfile.mkstemp(prefix="singval-show-", suffix=".png")
    os.close(fd)
    pl.screenshot(name)
    pl.close()
    try:
        from IPython.display import Image
    except ImportError:
        return Path(name)
    img = Image(filename=name)
    os.unlink(name)
    return img
