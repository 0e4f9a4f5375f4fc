"""Volumetric parameterisation onto a cube (paper §6.1, Figure 3, Table 1).

Pipeline of :func:`parameterize`:

1. surface (named sample / file / arrays) → checks (closed, connected, genus 0) → fTetWild tets
   (cached) → centred, scaled to unit volume (the target cube ``[-1/2, 1/2]³`` has volume 1, so the
   identity-like energy is 3 and energies compare across models);
2. boundary → sphere (mean-value embedding, Möbius centring, optional area equalisation) → cube
   (tangent-adjusted radial map, axes along the shape's principal axes) → per-triangle cube faces,
   repaired and refined (:mod:`.cube`); corners are the 8 vertices where three faces meet;
3. harmonic extension of the boundary positions (one sparse solve);
4. ``f_init`` (the analogue of Aigerman & Lipman's ``f_aig``): minimise ``Σ_j |t_j| ||A_j - A_j^h||²``
   (distance to the harmonic map) s.t. bcd(k), each boundary vertex on its face(s) (one fixed
   coordinate per face, two free inside it; corners fixed); phase-I when the anchors of the
   (possibly flipped) harmonic map make it infeasible;
5. ``f_our``: minimise the Dirichlet energy ``Σ_j |t_j| ||A_j||²`` s.t. the same constraints, from
   ``f_init``; certified by SVD from the final positions.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from singval.apps.common import IterationLog, certify_map
from singval.apps.parameterization.cube import FACE_NAMES, CubeBoundary, face_normals
from singval.apps.parameterization.prepare import Prepared, initial_map, prepare
from singval.apps.result import BOUND_VIOLATED, CERTIFIED, MapResult
from singval.constraints import bcd, fix_coordinates
from singval.energies import dirichlet, distance_to
from singval.errors import BoundError, InfeasibleError
from singval.iterate import solve
from singval.iterate.phase1 import Phase1Mode
from singval.maps import SimplicialMap
from singval.options import CERTIFY, PARAM, PARAM_LOOP, SOLVER
from singval.solvers.presets import resolve_preset

__all__ = ["Prepared", "distance_to", "feasible_start", "initial_map", "parameterize", "prepare", "timing_summary"]

log = logging.getLogger("singval.parameterization")

#: Relative tightening of bcd(k) inside SINGVAL_ADMM (its ``margin`` option) used by :func:`parameterize`.
ADMM_MARGIN = 1e-3


def timing_summary(rows: list[dict]) -> dict:
    """Per-stage totals of the per-solve times (``rewrite``, ``compile``, ``solve``) and solve counts."""
    out: dict[str, dict] = {}
    for r in rows:
        st = r.get("stage", "?")
        d = out.setdefault(st, {"solves": 0, "rewrite": 0.0, "compile": 0.0, "solve": 0.0, "phase1_solves": 0})
        if "compile_time" not in r:
            continue
        d["solves"] += 1
        d["phase1_solves"] += int(r.get("phase") == "phase1")
        d["rewrite"] += float(r.get("rewrite_time") or 0.0)
        d["compile"] += float(r.get("compile_time") or 0.0)
        d["solve"] += float(r.get("solve_time") or 0.0)
    return out


def _boundary_check(U: NDArray, cb: CubeBoundary) -> dict:
    """How far the boundary vertices' free coordinates leave the cube, and boundary triangles facing inward."""
    b = np.flatnonzero(cb.mask)
    over = float(max(0.0, np.abs(U[b]).max() - 0.5))
    F = cb.faces
    nrm = np.cross(U[F[:, 1]] - U[F[:, 0]], U[F[:, 2]] - U[F[:, 0]])
    facing = np.einsum("ij,ij->i", nrm, face_normals()[cb.labels])
    return {"max_outside_cube": over, "inverted_boundary_triangles": int(np.sum(facing <= 0))}


def _loop(fmap: SimplicialMap, objective: cp.Expression, cons: list, *, stage: str, log_rows: IterationLog,
          solver: str | None, max_iters: int, tol: float | None, preset: str, solver_options: dict | None,
          phase1: Phase1Mode = "auto"):
    sub = IterationLog(fmap, log_rows.progress, stage=stage)
    prob = cp.Problem(cp.Minimize(objective), cons)
    try:
        res = solve(prob, solver=solver, max_iters=max_iters, tol=tol, preset=preset, phase1=phase1,
                    solver_options=solver_options, callback=sub)
    finally:
        log_rows.rows.extend(sub.rows)
    return res


def _phase1_solver(phase1_solver: str | None, solver: str | None) -> tuple[str, dict | None]:
    """The regional phase-I's solver and options.

    SINGVAL_ADMM asked for: its own phase-I on every region. None: after SINGVAL_ADMM, SINGVAL_ADMM with its
    ``"auto"`` rule (its own phase-I on regions of at least ``PHASE1_ADMM_MIN_ELEMENTS`` tets, 0: all), else
    Clarabel.
    """
    if phase1_solver:
        name = phase1_solver.upper()
        return name, ({"phase1_solver": name} if name == "SINGVAL_ADMM" else None)
    return ("SINGVAL_ADMM" if (solver or "").upper() == "SINGVAL_ADMM" else "CLARABEL"), None


def _log_row(log_rows: IterationLog, row: dict) -> None:
    """Keep a repair row and pass it on to the progress callback (if any)."""
    log_rows.rows.append(row)
    if log_rows.progress:
        log_rows.progress(row)


def feasible_start(fmap: SimplicialMap, k: float, fixed: tuple, *, log_rows: IterationLog, solver: str = "CLARABEL",
                   rings: int = 2, phase1_max_iters: int = 30, margin: float = 1e-3,
                   solver_options: dict | None = None) -> dict:
    """Phase-I: move ``fmap`` to a map with ``σmax/σmin <= k (1 - margin)`` and no flips, by local repair.

    See :func:`singval.apps.parameterization.repair.repair`: regional phase-I problems around the violating
    tets, solved with a conic ``solver``; the rest of the map does not move. Does nothing when the map
    already meets the bound.

    Parameters
    ----------
    fmap : SimplicialMap
        Holds the starting map; on return, the feasible map (anchors at its rotations).
    k : float
    fixed : (vertices (c,), axes (c,), values (c,))
        The boundary constraints.
    log_rows : IterationLog
    solver : str
        Solver of the regional phase-I problems (SINGVAL_ADMM runs its own phase-I, others through CVXPY).
    rings, phase1_max_iters, margin, solver_options
        See :func:`~singval.apps.parameterization.repair.repair`.

    Returns
    -------
    dict
        ``solves``, ``rounds``, ``region_tets`` (per attempt), ``time``, and ``violation``
        (``max_j σmax - k σmin`` of the result, by SVD; < 0).

    Raises
    ------
    InfeasibleError
        Phase-I fails even in the largest region tried; ``slack`` is its total slack.
    """
    from singval.apps.parameterization.repair import repair

    U, info = repair(fmap.V, fmap.T, fmap.U, k, fixed, solver=solver, rings=rings,
                     phase1_max_iters=phase1_max_iters, margin=margin, solver_options=solver_options,
                     progress=lambda row: _log_row(log_rows, row))
    fmap.set(U)
    info["violation"] = _violation(fmap.differentials(), k)
    return info


def _violation(A: NDArray[np.float64], k: float) -> float:
    """``max_j σmax(A_j) - k σmin(A_j)`` with ``σmin`` negated where ``det A_j < 0`` (flips count as violations)."""
    s = np.linalg.svd(A, compute_uv=False)
    smin = np.where(np.linalg.det(A) > 0, s[:, -1], -s[:, -1])
    return float(np.max(s[:, 0] - k * smin))


def parameterize(
    source: str | Any,
    *,
    edge_length_fac: float = PARAM.edge_length_fac,
    max_faces: int | None = PARAM.max_faces,
    tetwild_options: dict | None = None,
    k: float = PARAM.k,
    solver: str | None = SOLVER.name,
    max_iters: int = PARAM_LOOP.max_iters,
    init_max_iters: int = PARAM_LOOP.init_max_iters,
    phase1_max_iters: int = PARAM_LOOP.phase1_max_iters,
    phase1_solver: str | None = PARAM_LOOP.phase1_solver,
    tol: float | None = PARAM_LOOP.tol,
    preset: str = SOLVER.tolerance,
    solver_options: dict | None = None,
    balance_steps: int = PARAM.balance_steps,
    init: str = PARAM.init,
    rtol: float = CERTIFY.rtol,
    cache: bool = PARAM.cache,
    cache_dir: str | None = None,
    name: str | None = None,
    progress: Callable[[dict], None] | None = None,
    tolerance: str | None = None,
) -> MapResult:
    """Map a closed genus-0 volume onto the cube ``[-1/2, 1/2]³`` with conformal distortion at most ``k``.

    Parameters
    ----------
    source : str, PathLike or tuple (V (n, 3), F (b, 3))
        A named sample (``"cow"``, ``"bone"``, ``"bunny"``, ``"airplane"``, ``"sphere"``), a surface file
        (.obj/.off/.ply/.stl), or surface arrays.
    edge_length_fac : float
        fTetWild target edge length relative to the bounding-box diagonal (smaller: more tets).
    max_faces : int, optional
        Decimate the surface to at most this many triangles before tetrahedralising (faster fTetWild).
    tetwild_options : dict, optional
        More fTetWild options (``epsilon``: envelope size relative to the bounding box, ``coarsen``).
    k : float, > 1
        Bound on the conformal distortion ``σmax/σmin`` of every tet (bcd), for both maps.
    solver : str, optional
        ``"SINGVAL_ADMM"``, ``"SCS"``, ``"CLARABEL"``...; default by size (:func:`singval.solve`).
    max_iters, init_max_iters, phase1_max_iters : int
        Most re-anchoring iterations for ``f_our`` / ``f_init`` / each regional phase-I (:func:`feasible_start`).
    phase1_solver : str, optional
        Solver of the regional phase-I problems ("SINGVAL_ADMM": the ADMM's own phase-I on every region).
        Default: after SINGVAL_ADMM, SINGVAL_ADMM's automatic choice (its phase-I from
        ``PHASE1_ADMM_MIN_ELEMENTS`` tets, now every region), else Clarabel.
    tol : float, optional
        Relative objective decrease that stops the loop (default: per solver).
    preset : {"low", "default", "high"}
        Solver tolerance preset (``tolerance``: its deprecated name).
    solver_options : dict, optional
        Extra solver options (override the tolerance preset).
    balance_steps : int
        Area-balancing steps of the sphere image (see :func:`prepare`); 0 keeps it near-conformal.
    init : {"asap", "ball", "harmonic"}
        Interior of the starting map (:func:`initial_map`).
    rtol : float
        Relative tolerance of the certificate (``max σmax/σmin <= k (1 + rtol)``).
    cache, cache_dir
        Tetrahedralisation cache.
    name : str, optional
        Label of the model.
    progress : callable, optional
        Called with a dict per solve (``stage`` "init" or "dirichlet", phase, objective,
        max_distortion, flips, times).

    Returns
    -------
    MapResult
        ``app="parameterization"``; ``V``, ``T`` the normalised (and refined) rest mesh, ``U`` the map;
        ``objective`` = ``f_our``; ``per_element["dirichlet"]`` the Dirichlet energy density
        ``||A_j||_F²`` of ``f_our`` per tet (``f = Σ_j |t_j| ||A_j||²``), also ``"dirichlet_init"``,
        ``"distortion"``; ``extra`` has ``f_init``, ``f_our``, ``k``, ``iterations``,
        ``init_iterations``, ``phase1_solves``, timing (compile vs solve per stage) and the layout facts.

    Raises
    ------
    MeshError
        Open / disconnected / genus > 0 surface (message names the boundary edges / genus), a failed
        tetrahedralisation, or a boundary too coarse for a cube layout.
    BoundError
        ``k`` not a finite number > 1.
    InfeasibleError
        Phase-I cannot reach a map with distortion ``<= k`` (``slack``: the smallest largest violation
        ``max_j σmax - k σmin`` reached).
    """
    t_start = time.perf_counter()
    preset = resolve_preset(preset, tolerance, "parameterize")
    if k is None or not np.isfinite(k) or k <= 1:
        raise BoundError(f"parameterize: k must be a finite number > 1 (a cube map is never conformal); got {k}.")
    prep = prepare(source, edge_length_fac=edge_length_fac, max_faces=max_faces, tetwild_options=tetwild_options,
                   balance_steps=balance_steps, init=init, cache=cache, cache_dir=cache_dir, name=name)
    V, T, cb = prep.V, prep.T, prep.boundary
    verts, axes, vals = cb.constraints()
    opts = dict(solver_options or {})
    if (solver or "").upper() == "SINGVAL_ADMM":
        # the ADMM stops at a per-element primal residual; when it hits its iteration cap the map can exceed
        # k by ~5e-4 relative (measured), more than the certificate's 1e-4: tighten the bound inside the ADMM
        opts.setdefault("margin", ADMM_MARGIN)
    rows = IterationLog(SimplicialMap(V, T), progress)
    t_prep = time.perf_counter() - t_start

    # ---- f_init: closest bounded-distortion map to the harmonic map (Aigerman & Lipman's role)
    fmap0 = SimplicialMap(V, T, U0=prep.U_harmonic)
    A_h = fmap0.differentials()
    try:
        p1_name, p1_opts = _phase1_solver(phase1_solver, solver)
        p1 = feasible_start(fmap0, k, (verts, axes, vals), log_rows=rows, solver=p1_name,
                            phase1_max_iters=phase1_max_iters, solver_options=p1_opts)
    except InfeasibleError as exc:
        raise InfeasibleError(
            f"{prep.name} ({len(T)} tets): no map onto the cube with conformal distortion <= {k:g} was found from the "
            f"starting map ({prep.info['harmonic']['flips']} flipped tets, median distortion "
            f"{prep.info['harmonic']['median_distortion']:.3g}): {exc} Raise k, or refine the mesh (smaller "
            "edge_length_fac).", slack=exc.slack) from exc
    res0 = _loop(fmap0, distance_to(fmap0, A_h), bcd(fmap0, k) + fix_coordinates(fmap0, verts, axes, vals),
                 stage="init", log_rows=rows, solver=solver, max_iters=init_max_iters, tol=tol,
                 preset=preset, solver_options=opts, phase1="never")
    U_init = fmap0.U
    cert0 = certify_map(fmap0, [("bcd", k)], rtol=rtol)
    A0 = fmap0.differentials()
    f_init = float(np.sum(fmap0.volumes * np.sum(A0 * A0, axis=(1, 2))))
    if not cert0.ok:
        log.warning("%s: f_init violates the bound (worst %.3g, %d flips)", prep.name, cert0.worst_violation,
                    cert0.flips)

    # ---- f_our: Dirichlet energy from f_init
    fmap = SimplicialMap(V, T, U0=U_init)
    res = _loop(fmap, dirichlet(fmap), bcd(fmap, k) + fix_coordinates(fmap, verts, axes, vals), stage="dirichlet",
                log_rows=rows, solver=solver, max_iters=max_iters, tol=tol, preset=preset,
                solver_options=opts, phase1="never")
    cert = certify_map(fmap, [("bcd", k)], rtol=rtol)
    A = fmap.differentials()
    dens = np.sum(A * A, axis=(1, 2))
    f_our = float(np.sum(fmap.volumes * dens))
    U = fmap.U
    fixed_err = float(np.max(np.abs(U[verts, axes] - vals))) if verts.size else 0.0
    corners = cb.corners
    status = CERTIFIED if cert.ok and cert.flips == 0 else BOUND_VIOLATED
    # iterations: re-anchoring steps of each stage, the Clarabel steps that finish SINGVAL_ADMM's work included; a
    # step resumed in the ADMM (Session.resume) is recorded twice under one index and counted once
    main = {(r.get("phase"), r.get("index")) for r in rows.rows
            if r.get("stage") == "dirichlet" and r.get("phase") in ("main", "polish")}
    init_main = {(r.get("phase"), r.get("index")) for r in rows.rows
                 if r.get("stage") == "init" and r.get("phase") in ("main", "polish")}
    extra = {
        "model": prep.name, "k": float(k), "f_init": f_init, "f_our": f_our,
        "f_harmonic": prep.info["harmonic"]["energy"],
        "iterations": len(main), "init_iterations": len(init_main),
        "phase1_solves": p1["solves"], "phase1_rounds": p1["rounds"], "phase1_region_tets": p1["region_tets"],
        "phase1_time": p1.get("time", 0.0), "phase1_violation": p1["violation"], "loop_status": res.status,
        "init_loop_status": res0.status,
        "monotone": res.monotone, "init_certificate": cert0.summary(),
        "max_distortion": float(cert.distortion.max()), "flips": int(cert.flips),
        "fixed_coordinate_error": fixed_err,
        "corners": {str(int(v)): U[v].round(12).tolist() for v in corners},
        "boundary": _boundary_check(U, cb), "boundary_init": _boundary_check(U_init, cb),
        "faces": {FACE_NAMES[f]: int(np.sum(cb.labels == f)) for f in range(6)},
        "timing": timing_summary(rows.rows), "prepare_time": t_prep,
        "fraction_within_1pct_of_k": float(np.mean(cert.distortion >= k * (1 - 1e-2))),
        **{key: val for key, val in prep.info.items()},
    }
    A_init_dens = np.sum(A0 * A0, axis=(1, 2))
    return MapResult(app="parameterization", V=V, T=T, U=U, certificate=cert, status=status, objective=f_our,
                     solver=res.solver, solver_version=res.solver_version, iterations=rows.rows, extra=extra,
                     per_element={"dirichlet": dens, "dirichlet_init": A_init_dens, "distortion": cert.distortion},
                     total_time=time.perf_counter() - t_start)
