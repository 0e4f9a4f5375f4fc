"""The files of a run folder: ``result.json``, ``mesh.vtu``, ``convergence.png``, ``distortion_hist.png``,
``render.png`` (and ``run.log``, written by :mod:`singval.runs.progress`).

The certificate in ``result.json`` is recomputed here from the final vertex positions (numpy SVD of
the differentials of ``V -> U``) against the bounds the app certified, independently of the
app's own check; a disagreement makes the status ``bound_violated``.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from singval.apps.result import BOUND_VIOLATED, CERTIFIED, MapResult
from singval.atomic import atomic_target
from singval.config.models import DeformationConfig, QuasiconformalConfig, RunConfigBase

__all__ = [
    "certificate_of",
    "distortion_bound",
    "history_totals",
    "jsonable",
    "write_failure_outputs",
    "write_json",
    "write_map_outputs",
]

log = logging.getLogger(__name__)


def jsonable(obj: Any) -> Any:
    """Plain JSON data: numpy scalars/arrays to Python, NaN and ±inf to ``None``, paths to str."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write JSON atomically (temporary file, then rename); NaN/inf become null."""
    path = Path(path)
    text = json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"  # fails before anything is written
    with atomic_target(path, suffix=".tmp") as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def certificate_of(V: np.ndarray, T: np.ndarray, U: np.ndarray, bounds: Mapping[str, float], rtol: float):
    """Certificate of the map ``V -> U`` (SVD of its differentials) against ``bounds``.

    Parameters
    ----------
    V, U : ndarray, shape (n, d) ; T : ndarray, shape (m, d+1)
    bounds : mapping
        ``sigma_max``, ``sigma_min``, ``distortion`` values and ``orientation`` (as in
        :attr:`singval.metrics.Certificate.bounds`).
    rtol : float

    Returns
    -------
    singval.metrics.Certificate
    """
    from singval.mesh import element_differentials
    from singval.metrics import certify

    A = element_differentials(V, T, U)
    kw: dict[str, Any] = {k: float(bounds[k]) for k in ("sigma_max", "sigma_min", "distortion") if k in bounds}
    return certify(A, orientation="orientation" in bounds, rtol=rtol, **kw)


def distortion_bound(cfg: RunConfigBase, result: MapResult | None = None) -> tuple[float | None, str]:
    """The bound on ``σmax/σmin`` a config asks for, and its label (for plots).

    bcd(k): k. bi(k) and bsi(k): k² (implied: σmax/σmin <= k / (1/k)). eqc: the final certified k.
    """
    if isinstance(cfg, DeformationConfig) and cfg.constraints:
        vals = [(float(c.k) if c.type == "bcd" else float(c.k) ** 2, c.type) for c in cfg.constraints]
        k, kind = min(vals)
        return k, ("bcd bound" if kind == "bcd" else f"{kind}: implied bound k²")
    if isinstance(cfg, QuasiconformalConfig) and result is not None:
        final_k = result.extra.get("final_k")
        return (float(final_k), "final eqc k") if final_k is not None and np.isfinite(final_k) else (None, "")
    return None, ""


def history_totals(rows: Sequence[Mapping[str, Any]]) -> dict:
    """Counts and summed times over the progress rows."""
    phases: dict[str, int] = {}
    for r in rows:
        ph = str(r.get("phase", "?"))
        phases[ph] = phases.get(ph, 0) + 1

    def total(key: str) -> float:
        return float(sum(float(r.get(key) or 0.0) for r in rows))

    return {"solves": len(rows), "solves_per_phase": phases, "main_iterations": phases.get("main", 0),
            "compile_time": total("compile_time"), "solve_time": total("solve_time"),
            "rewrite_time": total("rewrite_time"), "reanchor_time": total("reanchor_time"),
            "solver_iterations": int(sum(int(r.get("solver_iterations") or 0) for r in rows))}


def _pad3(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    return X if X.shape[1] == 3 else np.column_stack([X, np.zeros(len(X))])


def _render(U: np.ndarray, T: np.ndarray, dist: np.ndarray, path: Path, title: str,
            bound: float | None = None) -> str | None:
    """render.png; returns None or why it could not be made (a run does not fail for a picture)."""
    from singval.viz import RenderError, color_range, field_color_range, render_mesh

    fin = dist[np.isfinite(dist)]
    scalars, name, clim = dist, "distortion", field_color_range("distortion", dist, bound)  # as in singval view
    if fin.size and fin.max() > 10 * max(fin.min(), 1.0):
        with np.errstate(divide="ignore"):
            scalars, name = np.log10(dist), "log10 dist"
        bound = None if bound is None else float(np.log10(bound))
        clim = color_range(scalars, bound, floor=0.0)
    try:
        render_mesh(U, T, path, cell_scalars=scalars, scalar_name=name, title=title, bound=bound, clim=clim)
    except (RenderError, RuntimeError, OSError) as exc:
        log.warning("render.png not written: %s", exc)
        return f"{type(exc).__name__}: {exc}"
    return None


def write_map_outputs(result: MapResult, cfg: RunConfigBase, inputs: Any, folder: Path) -> dict:
    """Write ``mesh.vtu`` and the plots of a :class:`~singval.apps.result.MapResult`; return its
    ``result.json`` fields (status, certificate, history, ...).

    The status is ``certified`` only when the app says so *and* the independent SVD certificate of
    the final positions agrees.
    """
    from singval.mesh import save

    folder = Path(folder)
    V, T, U = np.asarray(result.V, float), np.asarray(result.T, np.int64), np.asarray(result.U, float)
    app_cert = result.certificate
    cert = certificate_of(V, T, U, app_cert.bounds, app_cert.rtol)
    status = result.status
    notes: list[str] = []
    if status == CERTIFIED and not cert.ok:
        status = BOUND_VIOLATED
        notes.append("the app reported 'certified' but the independent SVD certificate of the final positions "
                     f"does not hold (worst violation {cert.worst_violation:.3g}, flips {cert.flips})")
    if status not in (CERTIFIED, BOUND_VIOLATED):
        status = BOUND_VIOLATED
        notes.append(f"unknown app status {result.status!r}")
    for n in notes:
        log.error(n)
    dist = np.asarray(cert.distortion, dtype=float)
    cell = {"sigma_max": cert.sigma_max, "sigma_min": cert.sigma_min, "distortion": dist, "det": cert.det}
    for k, v in (result.per_element or {}).items():
        v = np.asarray(v, dtype=float)
        if v.shape[:1] == (len(T),) and k not in cell:
            cell[k] = v
    save(folder / "mesh.vtu", _pad3(U), T, point_data={"rest": _pad3(V), "displacement": _pad3(U) - _pad3(V)},
         cell_data=cell)
    bound, bound_label = distortion_bound(cfg, result)
    name = cfg.name or cfg.app
    bounded = bool(cert.bounds)
    verdict = status if bounded else "no bound requested"
    plot_title = f"{name} ({cfg.app}, {result.solver}): {verdict}"
    from singval.runs.plots import plot_convergence, plot_distortion_hist

    plot_convergence(result.iterations, folder / "convergence.png", title=plot_title, bound=bound)
    plot_distortion_hist(dist, folder / "distortion_hist.png", bound=bound, bound_label=bound_label, title=plot_title)
    fin = dist[np.isfinite(dist)]
    render_problem = _render(U, T, dist, folder / "render.png",
                             f"{name}: max distortion {fin.max() if fin.size else float('nan'):.4g}, "
                             f"flips {cert.flips}", bound)
    summary = cert.summary()
    summary["fraction_within_5pct_of_max_distortion"] = float(np.mean(dist >= 0.95 * fin.max())) if fin.size else None
    summary["app_reported"] = app_cert.summary()
    files = ["result.json", "run.log", "mesh.vtu", "convergence.png", "distortion_hist.png"]
    if render_problem is None:
        files.append("render.png")
    return {
        "status": status,
        "objective": result.objective,
        "solver": {"name": result.solver, "version": result.solver_version},
        "mesh": {"dim": int(V.shape[1]), "n_vertices": len(V), "n_elements": len(T),
                 "handle_vertices": int(sum(len(h.vertices) for h in getattr(inputs, "handles", [])))},
        "iterations": int(result.extra.get("n_iterations", history_totals(result.iterations)["main_iterations"])),
        "certificate": summary,
        "bounded": bool(bounded),
        "distortion_bound": {"value": bound, "label": bound_label} if bound is not None else None,
        "extra": result.extra,
        "history": result.iterations,
        "totals": {**history_totals(result.iterations), "app_time": result.total_time},
        "notes": notes,
        "render": "ok" if render_problem is None else render_problem,
        "files": files,
    }


def write_failure_outputs(rows: Sequence[dict], cfg: RunConfigBase, folder: Path, status: str) -> dict:
    """Files of a run that ended without a map (infeasible, solver error): the convergence plot of the
    solves that did run. Returns ``result.json`` fields."""
    from singval.runs.plots import plot_convergence

    files = ["result.json", "run.log"]
    if rows:
        bound, _ = distortion_bound(cfg)
        plot_convergence(rows, Path(folder) / "convergence.png", title=f"{cfg.name or cfg.app} ({cfg.app}): {status}",
                         bound=bound)
        files.append("convergence.png")
    return {"history": list(rows), "totals": history_totals(rows),
            "iterations": history_totals(rows)["main_iterations"], "certificate": None, "files": files}
