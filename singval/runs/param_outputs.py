"""The files of a ``parameterization`` run (paper §6.1, Figure 3, Table 1): ``mesh.vtu`` (the map onto the
cube, with per-tet Dirichlet energy and distortion as cell data), ``figure3.png`` (rest mesh and cube image side
by side, whole and cut open), ``convergence.png``, ``distortion_hist.png`` and the ``result.json`` fields.

The facts are recomputed here from the final positions, independently of the app: the SVD certificate of
the differentials of ``V -> U`` against bcd(k) with orientation (:func:`singval.runs.outputs.certificate_of`),
``f_our = Σ_j |t_j| ||A_j||_F²`` with the rest volumes ``|t_j|``, and where the boundary vertices are
(on the surface of the cube ``[-1/2, 1/2]³``). The status is ``certified`` only when the app and the
recomputed certificate agree.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from singval.apps.result import BOUND_VIOLATED, CERTIFIED, MapResult
from singval.config.models import ParameterizationConfig
from singval.runs.outputs import certificate_of, history_totals
from singval.viz.colors import field_color_range

__all__ = ["boundary_facts", "render_figure3", "write_param_outputs"]

log = logging.getLogger(__name__)

#: Relative disagreement of the recomputed ``f_our`` with the app's that is reported in the notes.
F_RTOL = 1e-6


def boundary_facts(V: np.ndarray, T: np.ndarray, U: np.ndarray) -> dict:
    """Where the boundary vertices of the rest mesh end: ``max_outside_cube`` (how far any leaves
    ``[-1/2, 1/2]³``) and ``max_off_cube_surface`` (largest ``| ||U_v||_∞ - 1/2 |``: 0 when every one is on a face)."""
    from singval.mesh import boundary_faces

    b = np.unique(boundary_faces(T))
    inf_norm = np.abs(U[b]).max(axis=1)
    return {"n_boundary_vertices": int(b.size), "max_outside_cube": float(max(0.0, inf_norm.max() - 0.5)),
            "max_off_cube_surface": float(np.abs(inf_norm - 0.5).max())}


def render_figure3(V: np.ndarray, T: np.ndarray, U: np.ndarray, scalars: np.ndarray, path: Path, *, name: str,
                   scalar_name: str, clim: tuple[float, float] | None, axis: int = 2,
                   bound: float | None = None) -> Path:
    """Figure 3 style: the rest mesh and its cube image, then both cut open at the rest mid-plane.

    Parameters
    ----------
    V, U : ndarray, shape (n, 3) ; T : ndarray, shape (m, 4)
    scalars : ndarray, shape (m,)
        Per-tet colour (distortion or Dirichlet energy density).
    path : Path
    name, scalar_name : str
    clim : (float, float) or None
    axis : int
        The cut keeps the tets whose rest centroid has coordinate ``axis`` <= 0 (the rest mesh is centred).
    bound : float, optional
        Marked on the colour bar (the bcd bound k when colouring by distortion).
    """
    from singval.viz import render_surfaces

    keep = V[T].mean(axis=1)[:, axis] <= 0.0
    cut = T[keep]
    axis_name = "xyz"[axis]
    return render_surfaces(
        [(V, T), (U, T), (V, cut), (U, cut)], path,
        cell_scalars=[scalars, scalars, scalars[keep], scalars[keep]], scalar_name=scalar_name, clim=clim,
        titles=[f"{name}: rest mesh", "cube image", f"rest, cut at {axis_name} = 0", "image of the cut"],
        show_edges=len(T) <= 20000, bound=bound)


def _figure(V, T, U, scalars, path, **kw) -> str | None:
    from singval.viz import RenderError

    try:
        render_figure3(V, T, U, scalars, path, **kw)
    except (RenderError, RuntimeError, OSError, ValueError) as exc:
        log.warning("figure3.png not written: %s", exc)
        return f"{type(exc).__name__}: {exc}"
    return None


def _times(result: MapResult) -> dict:
    e = result.extra
    tm = e.get("timing", {})

    def stage(s: str, what: str) -> float:
        return float(tm.get(s, {}).get(what, 0.0))

    return {"total": float(result.total_time), "prepare": float(e.get("prepare_time", 0.0)),
            "phase1": float(e.get("phase1_time", 0.0)),
            "init_compile": stage("init", "compile") + stage("init", "rewrite"), "init_solve": stage("init", "solve"),
            "dirichlet_compile": stage("dirichlet", "compile") + stage("dirichlet", "rewrite"),
            "dirichlet_solve": stage("dirichlet", "solve")}


def write_param_outputs(result: MapResult, cfg: ParameterizationConfig, inputs: Any, folder: Path) -> dict:
    """Write the files of a :func:`~singval.apps.parameterization.parameterize` result; return its
    ``result.json`` fields (``facts``: ``f_init``, ``f_our``, ``k``, max distortion, flips, iterations, times)."""
    from singval.mesh import element_differentials, save, signed_volumes
    from singval.runs.plots import plot_convergence, plot_distortion_hist

    folder = Path(folder)
    V, T, U = np.asarray(result.V, float), np.asarray(result.T, np.int64), np.asarray(result.U, float)
    e = result.extra
    k, rtol = float(cfg.k), float(cfg.certify.rtol)
    cert = certificate_of(V, T, U, {"distortion": k, "orientation": True}, rtol)
    A = element_differentials(V, T, U)
    dens = np.einsum("mij,mij->m", A, A)
    vol = signed_volumes(V, T)
    f_our = float(vol @ dens)
    dist = np.asarray(cert.distortion, dtype=float)
    ok = bool(cert.ok and cert.flips == 0)
    status, notes = result.status, []
    if status == CERTIFIED and not ok:
        status = BOUND_VIOLATED
        notes.append("the app reported 'certified' but the independent SVD certificate of the final positions "
                     f"does not hold (max distortion {dist.max():.7g} vs k = {k:g}, flips {cert.flips})")
    elif status != CERTIFIED:
        status = BOUND_VIOLATED
        notes.append(f"the app reported {result.status!r}: the final map breaks bcd({k:g}) (max distortion "
                     f"{dist.max():.7g}, flips {cert.flips})")
    if abs(f_our - float(e["f_our"])) > F_RTOL * max(1.0, abs(f_our)):
        notes.append(f"f_our recomputed from the positions ({f_our:.10g}) differs from the app's ({e['f_our']:.10g})")
    bnd = boundary_facts(V, T, U)
    if bnd["max_off_cube_surface"] > 1e-6:
        notes.append(f"a boundary vertex is {bnd['max_off_cube_surface']:.3g} off the cube's surface")
    for n in notes:
        log.error(n)

    cell = {"sigma_max": cert.sigma_max, "sigma_min": cert.sigma_min, "distortion": dist, "det": cert.det,
            "dirichlet": dens, "volume": vol}
    if "dirichlet_init" in result.per_element:
        cell["dirichlet_init"] = np.asarray(result.per_element["dirichlet_init"], dtype=float)
    save(folder / "mesh.vtu", U, T, point_data={"rest": V, "displacement": U - V}, cell_data=cell)
    name = cfg.name or cfg.app
    title = f"{name} (parameterization, {result.solver}): {status}"
    plot_convergence(result.iterations, folder / "convergence.png", title=title, bound=k)
    plot_distortion_hist(dist, folder / "distortion_hist.png", bound=k, bound_label="bcd bound k", title=title)
    if cfg.color_by == "dirichlet":
        scalars, sname, clim, mark = dens, "Dirichlet ||A||²", None, None
    else:
        scalars, sname, clim, mark = dist, "distortion", field_color_range("distortion", dist, k), k
    picture = _figure(V, T, U, scalars, folder / "figure3.png", name=name, scalar_name=sname, clim=clim,
                      bound=mark)

    f_init = float(e["f_init"])
    times = _times(result)
    facts = {
        "model": e.get("model", inputs.name), "k": k, "f_init": f_init, "f_our": f_our, "f_our_app": float(e["f_our"]),
        "f_harmonic": e.get("f_harmonic"), "decrease_pct": 100.0 * (f_init - f_our) / f_init if f_init else None,
        "max_distortion": float(dist.max()), "flips": int(cert.flips), "certified": ok,
        "fraction_within_1pct_of_k": float(np.mean(dist >= k * (1 - 1e-2))),
        "iterations": int(e.get("iterations", 0)), "init_iterations": int(e.get("init_iterations", 0)),
        "phase1_solves": int(e.get("phase1_solves", 0)), "n_vertices": len(V), "n_tets": len(T),
        "rest_volume": float(vol.sum()), "fixed_coordinate_error": e.get("fixed_coordinate_error"), **bnd,
        "loop_status": e.get("loop_status"), "times": times,
    }
    headline = (f"{name}: {len(T)} tets, bcd(k = {k:g}): f_init {f_init:.6g} -> f_our {f_our:.6g} "
                f"({facts['iterations']} iterations), max distortion {dist.max():.6g}, flips {cert.flips}, "
                f"{times['total']:.1f} s")
    log.info("%s", headline)
    summary = cert.summary()
    summary["app_reported"] = result.certificate.summary()
    files = ["result.json", "run.log", "mesh.vtu", "convergence.png", "distortion_hist.png"]
    if picture is None:
        files.append("figure3.png")
    return {
        "status": status,
        "headline": headline,
        "objective": f_our,
        "solver": {"name": result.solver, "version": result.solver_version},
        "mesh": {"dim": 3, "n_vertices": len(V), "n_elements": len(T), "surface": inputs.surface},
        "iterations": facts["iterations"],
        "certificate": summary,
        "bounded": True,
        "distortion_bound": {"value": k, "label": "bcd bound k"},
        "facts": facts,
        "extra": e,
        "history": result.iterations,
        "totals": {**history_totals(result.iterations), "app_time": float(result.total_time)},
        "notes": notes,
        "picture": "ok" if picture is None else picture,
        "files": files,
    }
