"""What a run folder holds, read for the viewer: the facts of ``result.json``, the meshes of ``mesh.vtu``
(deformed, with the rest positions as point data), the ICP target and registration sequence, and the
pictures ``singval run`` wrote (convergence plot, rotation frames, Figure 3).

No maths here: every value shown comes from a file of the folder (see :mod:`singval.runs.outputs`,
``param_outputs``, ``icp_outputs``, ``rotation_outputs`` for what each app writes).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from singval.view.database import finite_number as _num
from singval.view.errors import ViewError

__all__ = ["FIELD_ORDER", "RunView", "field_bound", "load_run", "run_facts"]

#: Cell fields listed first (in this order) when a mesh has them; any other cell array follows.
FIELD_ORDER = ("distortion", "isometric_distortion", "dirichlet", "sigma_max", "sigma_min", "det")

#: Pictures of a run folder shown beside the scene, in this order (file name -> caption).
PICTURES = {
    "convergence.png": "convergence",
    "picture.png": "frames",
    "sequence.png": "registration sequence",
    "registration.png": "registration",
    "figure3.png": "Figure 3",
    "distortion_hist.png": "distortion histogram",
}


@dataclass
class RunView:
    """The parts of a run folder the viewer shows.

    Attributes
    ----------
    path : Path
    result : dict
        ``result.json`` as read.
    mesh : pyvista.UnstructuredGrid or None
        ``mesh.vtu``: deformed positions, point data ``rest`` (n, 3), one cell array per field (m,).
    fields : list of str
        Cell fields of ``mesh``, in :data:`FIELD_ORDER` first.
    target : pyvista.PolyData or None
        ICP: ``target.vtu``.
    sequence : ndarray, shape (s, n_source, 3), or None
        ICP: the registered source after each outer iteration (``sequence.npz``), faces in ``source_faces``.
    source_faces : ndarray, shape (f, 3), or None
    sequence_distortion : ndarray, shape (s, f), or None
        ICP: per-face isometric distortion of each step.
    sequence_labels : list of str
    pictures : dict
        Caption -> PNG path, for the files present.
    """

    path: Path
    result: dict
    mesh: Any = None
    fields: list[str] = field(default_factory=list)
    target: Any = None
    sequence: np.ndarray | None = None
    source_faces: np.ndarray | None = None
    sequence_distortion: np.ndarray | None = None
    sequence_labels: list[str] = field(default_factory=list)
    pictures: dict[str, Path] = field(default_factory=dict)

    @property
    def app(self) -> str:
        return str(self.result.get("app", "?"))

    @property
    def name(self) -> str:
        return str(self.result.get("name") or self.path.name)


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ViewError(f"{path.parent}: no result.json; `singval view` takes a folder written by `singval run` "
                        "(or a folder of one inside a `singval batch` output) or a results.sqlite.") from None
    except (OSError, ValueError) as exc:
        raise ViewError(f"{path}: cannot be read as JSON ({exc}); was the run interrupted?") from None
    if not isinstance(data, dict):
        raise ViewError(f"{path}: expected a JSON object, found {type(data).__name__}.")
    return data


def _read_mesh(path: Path):
    import pyvista as pv

    try:
        grid = pv.read(path)
    except Exception as exc:  # VTK's reader raises plain Exceptions on damaged files
        raise ViewError(f"{path}: cannot be read as a VTK mesh ({type(exc).__name__}: {exc}).") from None
    if grid.n_cells == 0:
        raise ViewError(f"{path}: the mesh has no cells.")
    return grid


def _ordered_fields(names: list[str]) -> list[str]:
    first = [f for f in FIELD_ORDER if f in names]
    return first + sorted(n for n in names if n not in first)


def _sequence(run: RunView) -> None:
    path = run.path / "sequence.npz"
    if not path.exists():
        return
    try:
        with np.load(path) as z:
            run.sequence = np.asarray(z["positions"], dtype=float)
            run.source_faces = np.asarray(z["faces"], dtype=np.int64)
            run.sequence_distortion = np.asarray(z["distortion"], dtype=float) if "distortion" in z else None
            run.sequence_labels = [str(s) for s in z["labels"]] if "labels" in z else []
    except (OSError, KeyError, ValueError) as exc:
        raise ViewError(f"{path}: cannot be read ({exc}); expected arrays positions (s, n, 3) and faces (f, 3).") \
            from None
    if run.sequence.ndim != 3 or run.sequence.shape[2] != 3 or len(run.sequence) == 0:
        raise ViewError(f"{path}: positions has shape {run.sequence.shape}; expected (steps, n, 3).")


def load_run(path: str | Path) -> RunView:
    """Read a run folder.

    Parameters
    ----------
    path : path
        A folder written by ``singval run`` (``result.json`` and, for mesh apps, ``mesh.vtu``).

    Returns
    -------
    RunView

    Raises
    ------
    ViewError
        No ``result.json``, or a damaged file.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise ViewError(f"{folder}: not a folder; pass a run folder (result.json, mesh.vtu) or a results.sqlite.")
    run = RunView(path=folder, result=_read_json(folder / "result.json"))
    if (folder / "mesh.vtu").exists():
        run.mesh = _read_mesh(folder / "mesh.vtu")
        run.fields = _ordered_fields([str(n) for n in run.mesh.cell_data])
    if (folder / "target.vtu").exists():
        run.target = _read_mesh(folder / "target.vtu").extract_surface()
    _sequence(run)
    run.pictures = {cap: folder / f for f, cap in PICTURES.items() if (folder / f).exists()}
    return run


def field_bound(result: dict, name: str) -> float | None:
    """The bound a run certified for a cell field (drawn on its colour bar), or None.

    ``distortion``: the run's distortion bound (bcd ``k``, bi/bsi ``k²``, the final eqc ``k``, the
    parameterisation's ``k``); ``isometric_distortion``: ICP's ``k_max``; ``sigma_max`` / ``sigma_min``:
    the certified σ bounds; ``det``: 0 when orientation is certified.
    """
    cert = result.get("certificate") or {}
    bounds = cert.get("bounds") or {}
    if name == "distortion":
        db = result.get("distortion_bound") or {}
        return _num(db.get("value")) if db.get("value") is not None else _num(bounds.get("distortion"))
    if name == "isometric_distortion":
        return _num(cert.get("k_max"))
    if name in ("sigma_max", "sigma_min"):
        return _num(bounds.get(name))
    if name == "det":
        return 0.0 if bounds.get("orientation") or cert.get("k_max") is not None else None
    return None


def _fmt(v: Any, digits: int = 6) -> str:
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def run_facts(result: dict) -> list[tuple[str, str]]:
    """The run's facts as (label, text) rows: status, certified bound and maximum, flips, solver, times."""
    cert = result.get("certificate") or {}
    totals = result.get("totals") or {}
    solver = result.get("solver") or {}
    rows: list[tuple[str, str]] = [("status", str(result.get("status", "?"))), ("app", str(result.get("app", "?")))]
    db = result.get("distortion_bound") or {}
    bound = db.get("value", cert.get("k_max"))
    if bound is not None:
        rows.append(("certified bound", f"{_fmt(bound)} ({db.get('label') or 'k_max'})"))
    for key, label in (("max_distortion", "max distortion"), ("max_sigma_max", "max σmax"),
                       ("min_sigma_min", "min σmin"), ("flips", "flips"), ("ok", "certificate holds")):
        if key in cert:
            rows.append((label, _fmt(cert[key])))
    if isinstance(solver, dict) and solver.get("name"):
        rows.append(("solver", f"{solver['name']} {solver.get('version') or ''}".strip()))
    if result.get("objective") is not None:
        rows.append(("objective", _fmt(result["objective"], 8)))
    if result.get("iterations") is not None:
        rows.append(("iterations", str(result["iterations"])))
    mesh = result.get("mesh") or {}
    if mesh.get("n_elements"):
        rows.append(("mesh", f"{mesh.get('n_vertices')} vertices, {mesh['n_elements']} elements"))
    for key, label in (("wall_time", "wall time"), ("app_time", "app time"), ("compile_time", "compile time"),
                       ("solve_time", "solve time")):
        if _num(totals.get(key)) is not None:
            rows.append((label, f"{float(totals[key]):.3g} s"))
    return rows
