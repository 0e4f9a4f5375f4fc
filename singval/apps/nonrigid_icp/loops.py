"""The two non-rigid ICP loops of paper §6.2 on a prepared (normalised, rigidly aligned) pair.

* :func:`bsi_loop` — bsi-ICP: minimise ``λ_f f_fit + λ_s f_aaap`` subject to the map being
  k-bounded scaled-isometric, ``k⁽ⁿ⁾ = 1 + nΔ`` (n = 1, 2, ...) capped at ``k_max``. ``k`` is a
  CVXPY Parameter and the fit's targets/weights are Parameters, so one ``cvxpy.Problem`` is
  built for the whole run; each outer step recomputes the correspondences and runs a few
  re-anchoring solves (:func:`singval.solve`). k grows monotonically, so the previous map is
  feasible for the next step (no phase-I after the start, which is the identity).
* :func:`baseline_loop` — minimise ``λ_f f_fit + λ_s f_aaap + λ_r f_arap`` with
  ``λ_r⁽ⁿ⁾ = λ_r^max / δⁿ`` floored at ``λ_r^min``: no singular-value constraint, so each
  step is local/global ARAP (polar rotations, then one sparse linear solve, factorised once
  per outer step).

Both use the same correspondences, fit weights, λ_s and number of outer/inner iterations.
n = 0 (k = 1) is skipped for bsi: the anchored convex piece of a 1-bounded map is the
single similarity ``s·R`` of the current anchors, so k = 1 cannot move away from the rigid
alignment that precedes the loop (which is the classical-ICP step the paper describes).
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from singval.apps.common import value_of
from singval.apps.nonrigid_icp.correspondence import CorrespondenceOptions, find_correspondences, fit_blocks
from singval.apps.nonrigid_icp.enclosing import Embedding
from singval.apps.nonrigid_icp.fit import FitTerm
from singval.apps.nonrigid_icp.geometry import boundary_edge_mask, closest_points
from singval.apps.nonrigid_icp.measures import isometric_distortion
from singval.constraints import bsi
from singval.energies import aaap
from singval.iterate import solve
from singval.maps import SimplicialMap
from singval.rotations import project_to_rotations

__all__ = ["Workspace", "LoopOutput", "bsi_loop", "baseline_loop", "k_schedule", "lambda_schedule"]

log = logging.getLogger("singval.icp")


@dataclass
class Workspace:
    """A pair ready for the loops (all in the same normalised frame).

    Attributes
    ----------
    MV, MT : ndarray, shapes (n, 3), (m, 4)
        Rest enclosing mesh.
    SV, SF : ndarray, shapes (ns, 3), (ks, 3)
        Source surface at rest (embedded in M).
    TV, TF : ndarray, shapes (nt, 3), (kt, 3)
        Target surface.
    embedding : Embedding
        ``SV = embedding.B @ MV``.
    corr : CorrespondenceOptions
    source_features, target_features : ndarray or None, shapes (ns, f), (nt, f)
    """

    MV: NDArray[np.float64]
    MT: NDArray[np.int64]
    SV: NDArray[np.float64]
    SF: NDArray[np.int64]
    TV: NDArray[np.float64]
    TF: NDArray[np.int64]
    embedding: Embedding
    corr: CorrespondenceOptions
    source_features: NDArray | None = None
    target_features: NDArray | None = None

    def __post_init__(self) -> None:
        self.target_boundary: NDArray[np.bool_] | None = boundary_edge_mask(self.TF)
        self.source_boundary: NDArray[np.bool_] | None = boundary_edge_mask(self.SF)
        if not self.target_boundary.any():
            self.target_boundary = None
        if not self.source_boundary.any():
            self.source_boundary = None

    def correspondences(self, P: NDArray):
        """Pairs for the current source positions ``P`` (ns, 3)."""
        return find_correspondences(P, self.SF, self.TV, self.TF, self.corr,
                                    target_boundary=self.target_boundary, source_boundary=self.source_boundary,
                                    source_features=self.source_features, target_features=self.target_features)

    def fit_errors(self, P: NDArray) -> tuple[float, float]:
        """RMS distance target → ``Φ(S)`` and ``Φ(S)`` → target, for source positions ``P`` (ns, 3)."""
        t2s = closest_points(self.TV, P, self.SF).distance
        s2t = closest_points(P, self.TV, self.TF).distance
        return float(np.sqrt(np.mean(t2s**2))), float(np.sqrt(np.mean(s2t**2)))


@dataclass
class LoopOutput:
    """What a loop returns (normalised frame).

    Attributes
    ----------
    U : ndarray, shape (n, 3)
        Final map of M.
    history : list of dict
        One row per outer iteration (plus the start, iteration 0).
    maps : list of ndarray (n, 3)
        The map after each row of ``history``.
    solves : list of dict
        One row per convex/linear solve.
    k : float or None
        Final bound (bsi).
    solver : str
    solver_version : str
    objective : float
    surfaces : list of ndarray (ns, 3) or None
        Source positions per history row when they are not ``B @ U`` (surface-only methods).
    """

    U: NDArray[np.float64]
    history: list[dict] = field(default_factory=list)
    maps: list[NDArray[np.float64]] = field(default_factory=list)
    solves: list[dict] = field(default_factory=list)
    k: float | None = None
    solver: str = ""
    solver_version: str = ""
    objective: float = float("nan")
    surfaces: list[NDArray[np.float64]] | None = None


def k_schedule(n_iterations: int, delta: float, k_max: float) -> list[float]:
    """``k⁽ⁿ⁾ = min(1 + nΔ, k_max)`` for n = 1..n_iterations."""
    return [min(1.0 + n * delta, k_max) for n in range(1, n_iterations + 1)]


def lambda_schedule(n_iterations: int, lambda_max: float, lambda_min: float, delta: float) -> list[float]:
    """``λ_r⁽ⁿ⁾ = max(λ_r^max / δⁿ, λ_r^min)`` for n = 0..n_iterations-1."""
    return [max(lambda_max / delta**n, lambda_min) for n in range(n_iterations)]


def _row(ws: Workspace, U: NDArray, it: int, t0: float, **extra) -> dict:
    P = ws.embedding.apply(U)
    t2s, s2t = ws.fit_errors(P)
    iso = isometric_distortion(ws.MV, ws.MT, U)
    row = {"iteration": it, "fit_rms": t2s, "fit_rms_source": s2t, "max_distortion": iso.max,
           "mean_distortion": iso.mean, "flips": iso.flips, "scale": iso.scale,
           "elapsed": time.perf_counter() - t0}
    row.update(extra)
    return row


#: SINGVAL_ADMM's widest margin in bsi-ICP (``AdmmOptions.margin_max``): each outer iteration's bound is a step of a
#: schedule, so a map up to 0.4 % inside it costs nothing, and widening instead of tightening the tolerance took the
#: bone pair from 11,110 to 4,365 ADMM iterations (architecture decision 38).
ICP_ADMM_MARGIN_MAX = 4e-3


def _admm_options(solver: str | None, options: dict | None) -> dict | None:
    """The user's solver options, with :data:`ICP_ADMM_MARGIN_MAX` unless set, for SINGVAL_ADMM."""
    if (solver or "").upper() != "SINGVAL_ADMM":
        return options
    return {"margin_max": ICP_ADMM_MARGIN_MAX, **(options or {})}


def bsi_loop(ws: Workspace, *, k_max: float, delta: float, n_iterations: int, inner_iterations: int,
             lambda_f: float, lambda_s: float, solver: str | None, solver_options: dict | None,
             preset: str, progress: Callable[[dict], None] | None) -> LoopOutput:
    """bsi-ICP (see the module docstring). Returns the final map and per-iteration history."""
    t0 = time.perf_counter()
    fmap = SimplicialMap(ws.MV, ws.MT)
    schedule = k_schedule(n_iterations, delta, k_max)
    k = cp.Parameter(nonneg=True, value=schedule[0], name="bsi_k")
    scale = bsi(fmap, k)
    fit = FitTerm(fmap, ws.embedding, isotropic=ws.corr.mode == "point")
    problem = cp.Problem(cp.Minimize(lambda_f * fit.expr + lambda_s * aaap(fmap)), scale.constraints)
    out = LoopOutput(U=fmap.U.copy())
    row = _row(ws, fmap.U, 0, t0, k=1.0, method="bsi")
    out.history.append(row)
    out.maps.append(fmap.U.copy())
    if progress is not None:
        progress(row)
    for n, kn in enumerate(schedule, start=1):
        k.value = kn
        t_corr = time.perf_counter()
        P = ws.embedding.apply(fmap.U)
        corr = ws.correspondences(P)
        fit.update(*fit_blocks(P, ws.SF, ws.TV, corr, ws.corr))
        t_corr = time.perf_counter() - t_corr
        records: list = []
        with warnings.catch_warnings():
            # bsi's `s * inv_pos(k)` makes the problem non-DPP; harmless here, since constant anchors
            # are recompiled every solve anyway (singval/lowering/rewrite.py)
            warnings.filterwarnings("ignore", message="You are solving a parameterized problem that is not DPP")
            res = solve(problem, solver=solver, max_iters=inner_iterations, preset=preset,
                        solver_options=_admm_options(solver, solver_options), callback=records.append)
        for r in records:
            d = r.to_dict()
            d["outer"] = n
            out.solves.append(d)
        main = [r for r in records if r.phase == "main"]
        row = _row(ws, fmap.U, n, t0, k=kn, method="bsi", objective=res.objective, loop_status=res.status,
                   solves=len(records), phase1=sum(r.phase == "phase1" for r in records),
                   solver_iterations=int(sum(r.solver_iterations or 0 for r in records)),
                   solve_time=float(sum(r.solve_time + r.compile_time + r.rewrite_time for r in records)),
                   correspondence_time=t_corr, fit_energy=fit.value(value_of(fmap.x)),
                   kept_forward=corr.stats["forward_kept"], kept_backward=corr.stats.get("backward_kept", 0),
                   bsi_scale=None if scale.s.value is None else float(scale.s.value),
                   last_step=main[-1].step if main else None)
        out.history.append(row)
        out.maps.append(fmap.U.copy())
        out.solver, out.solver_version, out.objective = res.solver, res.solver_version, res.objective
        log.info("bsi-ICP %d: k %.3f fit_rms %.4g max_dist %.4f flips %d (%d solves, %.1fs)", n, kn,
                 row["fit_rms"], row["max_distortion"], row["flips"], len(records), row["solve_time"])
        if progress is not None:
            progress(row)
    out.U = fmap.U.copy()
    out.k = float(value_of(k))
    return out


def baseline_loop(ws: Workspace, *, lambda_r_max: float, lambda_r_min: float, delta_r: float,
                  n_iterations: int, inner_iterations: int, lambda_f: float, lambda_s: float,
                  progress: Callable[[dict], None] | None) -> LoopOutput:
    """Baseline non-rigid ICP (see the module docstring): sparse linear solves, no conic solver."""
    t0 = time.perf_counter()
    fmap = SimplicialMap(ws.MV, ws.MT)
    fit = FitTerm(fmap, ws.embedding, isotropic=ws.corr.mode == "point")
    Haaap = fmap.aaap_hessian
    L = fmap.dirichlet_hessian
    D, w9 = fmap.D, fmap.volume_weights
    m = fmap.m
    x = fmap.V.ravel().copy()
    out = LoopOutput(U=fmap.V.copy(), solver="scipy.sparse (splu)", solver_version=_scipy_version())
    row = _row(ws, x.reshape(-1, 3), 0, t0, lambda_r=None, method="baseline")
    out.history.append(row)
    out.maps.append(x.reshape(-1, 3).copy())
    if progress is not None:
        progress(row)
    objective = float("nan")
    for n, lam in enumerate(lambda_schedule(n_iterations, lambda_r_max, lambda_r_min, delta_r), start=1):
        t_corr = time.perf_counter()
        P = ws.embedding.apply(x.reshape(-1, 3))
        corr = ws.correspondences(P)
        fit.update(*fit_blocks(P, ws.SF, ws.TV, corr, ws.corr))
        t_corr = time.perf_counter() - t_corr
        t_solve = time.perf_counter()
        H = (lambda_f * fit.H + lambda_s * Haaap + lam * L).tocsc()
        reg = 1e-12 * max(1.0, float(abs(H.diagonal()).max()))
        lu = spla.splu(H + reg * sp.eye(H.shape[0], format="csc"))
        g_fit = lambda_f * fit.info.linear()
        for _ in range(inner_iterations):
            R = project_to_rotations((D @ x).reshape(m, 3, 3))
            g = g_fit - 2.0 * lam * (D.T @ (w9 * R.ravel()))
            x = lu.solve(-0.5 * g)
            out.solves.append({"outer": n, "phase": "main", "status": "optimal"})
        R = project_to_rotations((D @ x).reshape(m, 3, 3))
        arap = float(np.sum(w9 * ((D @ x) - R.ravel()) ** 2))
        fval = fit.value(x)
        objective = lambda_f * fval + lambda_s * float(x @ (Haaap @ x)) + lam * arap
        row = _row(ws, x.reshape(-1, 3), n, t0, lambda_r=lam, method="baseline", objective=objective,
                   solves=inner_iterations, solve_time=time.perf_counter() - t_solve, correspondence_time=t_corr,
                   fit_energy=fval, kept_forward=corr.stats["forward_kept"],
                   kept_backward=corr.stats.get("backward_kept", 0))
        out.history.append(row)
        out.maps.append(x.reshape(-1, 3).copy())
        log.info("baseline ICP %d: lambda_r %.3g fit_rms %.4g max_dist %.4f flips %d", n, lam, row["fit_rms"],
                 row["max_distortion"], row["flips"])
        if progress is not None:
            progress(row)
    out.U = x.reshape(-1, 3).copy()
    out.objective = objective
    return out


def _scipy_version() -> str:
    import scipy

    return scipy.__version__
