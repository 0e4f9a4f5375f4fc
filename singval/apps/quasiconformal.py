"""Extremal quasiconformal maps (paper §6.1, eq. 15, Figures 1 and 4): minimise the maximal conformal
distortion subject to handle constraints, by a sequence of bcd feasibility problems."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from singval.apps.common import IterationLog, certify_map, harmonic_like_solve, stack_handles, value_of
from singval.apps.deformation import Init, initial_map
from singval.apps.handles import Handle
from singval.apps.result import BOUND_VIOLATED, CERTIFIED, MapResult
from singval.constraints import eqc, positions
from singval.energies import dirichlet
from singval.errors import BoundError, InfeasibleError
from singval.iterate import solve
from singval.maps import SimplicialMap
from singval.options import CERTIFY, EQC, EQC_LOOP, SOLVER
from singval.solvers.presets import resolve_preset

__all__ = ["extremal_quasiconformal"]


def extremal_quasiconformal(
    V: ArrayLike,
    T: ArrayLike,
    handles: Sequence[Handle],
    *,
    k0: float = EQC.k0,
    k_tol: float = EQC.k_tol,
    max_outer: int = EQC.max_outer,
    max_iters: int = EQC_LOOP.max_iters,
    energy_budget: float = EQC.energy_budget,
    early_reset: bool = EQC.early_reset,
    init: Init | ArrayLike = EQC.init,
    solver: str | None = SOLVER.name,
    solver_options: dict | None = None,
    tol: float | None = EQC_LOOP.tol,
    preset: str = SOLVER.tolerance,
    rtol: float = CERTIFY.rtol,
    progress: Callable[[dict], None] | None = None,
    tolerance: str | None = None,
) -> MapResult:
    """Minimise ``max_j σmax(A_j)/σmin(A_j)`` subject to the handles (paper eq. 15).

    For a fixed ``k`` the re-anchoring loop minimises ``τ`` subject to
    ``σmax(A_j) <= k σmin(A_j) + τ``; once ``τ < 0`` the map's certified
    maximal distortion is below ``k``, ``k`` is reset to it, and the loop runs
    again, until ``k`` decreases by at most ``k_tol``. ``k`` is a CVXPY
    Parameter: nothing about the mesh is rebuilt between steps.

    Eq. 15 alone is unbounded below whenever a map with distortion below ``k``
    exists: scaling the free vertices up lowers ``τ`` without limit (Clarabel
    reports ``unbounded`` on the Figure 1 cube at k = 50). A Dirichlet-energy
    budget ``Σ_j |t_j| ||A_j||² <= energy_budget · E_min`` (``E_min``: the least
    Dirichlet energy meeting the handles, one sparse solve) bounds the scale;
    it is anchor-free, so the previous iterate stays feasible (monotone ``τ``)
    and ``τ < 0`` still certifies a distortion below ``k``. Measured on a 5³ cube
    with random corners: the final ``k`` is 2.35 with budget 2 (active), 1.5494 for
    budgets 8, 32 and 128 (inactive at the end, final energy 4.2 E_min): a generous
    budget only stops the early, unbounded steps. ``extra["budget_active"]`` tells.

    Parameters
    ----------
    V : array_like, shape (n, d)
    T : array_like, shape (m, d+1)
    handles : sequence of Handle
    k0 : float
        Initial bound (the paper uses 50).
    k_tol : float
        Stop when ``k`` decreases by at most this.
    max_outer : int
        Most ``k`` steps.
    max_iters, solver, solver_options, tol, preset
        Passed to :func:`singval.solve` for each ``k`` step (``tolerance``: deprecated name of ``preset``).
    energy_budget : float
        Allowed Dirichlet energy as a multiple (> 1) of the least one meeting the handles.
    early_reset : bool
        Reset ``k`` as soon as a solve's map is certified (SVD, no flips) below ``k`` — with an
        exact solver that is the paper's ``τ < 0`` — instead of running each ``k`` step's loop
        to convergence.
    init : {"rest", "aaap", "arap"} or array (n, d)
    rtol : float
        Certificate tolerance.
    progress : callable, optional

    Returns
    -------
    MapResult
        ``extra["k_history"]`` holds the certified ``k`` of every step (non-increasing).

    Raises
    ------
    InfeasibleError
        No map with distortion below ``k0`` was found (``τ`` stayed >= 0).
    """
    t_start = time.perf_counter()
    preset = resolve_preset(preset, tolerance, "extremal_quasiconformal")
    if not np.isfinite(k0) or k0 < 1:
        raise BoundError(f"eqc: k0 must be >= 1; got {k0}.")
    if max_outer < 1:
        raise BoundError(f"eqc: max_outer (the most k steps) must be >= 1; got {max_outer}.")
    V = np.asarray(V, dtype=float)
    T = np.asarray(T, dtype=np.int64)
    n, d = V.shape
    idx, tgt = stack_handles(handles, n, d)
    log = IterationLog(SimplicialMap(V, T), progress)
    U0 = initial_map(V, T, idx, tgt, init, solver=solver, log=log, preset=preset)
    fmap = SimplicialMap(V, T, U0=U0)
    log.fmap = fmap
    if not energy_budget > 1:
        raise BoundError("eqc: energy_budget must be > 1 (a multiple of the least Dirichlet energy); "
                         f"got {energy_budget}.")
    U_h = harmonic_like_solve(fmap.dirichlet_hessian, idx, tgt, n, d, fallback=V)
    e_min = float(U_h.ravel() @ (fmap.dirichlet_hessian @ U_h.ravel()))
    budget = energy_budget * e_min
    prob_eqc = eqc(fmap, k0)
    cons = prob_eqc.constraints + (positions(fmap, idx, tgt) if len(idx) else [])
    cons.append(dirichlet(fmap) <= budget)
    prob = cp.Problem(prob_eqc.objective, cons)
    k_history: list[float] = []
    tau_history: list[float] = []
    best_U, best_k = None, np.inf
    res = None
    if early_reset:
        # the certificate decides: reset k as soon as a solve's map is certified below k
        # (with exact solves this is the paper's "tau < 0"; inexact first-order solves may
        # reach it with tau slightly off)
        log.stop_when = lambda row: row.get("phase") == "main" and row.get("flips", 1) == 0 \
            and row.get("max_distortion", np.inf) < float(value_of(prob_eqc.k)) * (1 - 1e-9)
    for step in range(max_outer):
        k = float(value_of(prob_eqc.k))
        log.fixed = {"k": k, "outer": step}
        res = solve(prob, solver=solver, max_iters=max_iters, tol=tol, preset=preset, callback=log,
                    solver_options=solver_options)
        tau = float(value_of(prob_eqc.tau))
        tau_history.append(tau)
        cert = certify_map(fmap, [])
        cond = float(cert.distortion.max()) if cert.flips == 0 else np.inf
        if cond < best_k:
            best_k, best_U = cond, fmap.U.copy()
        if step == 0 and not cond < k:
            raise InfeasibleError(f"eqc: no orientation-preserving map with distortion below k0 = {k0:g} found "
                                  f"(tau = {tau:.3g}, distortion {cond:.3g}); raise k0 or start from a better map.",
                                  slack=tau)
        if not cond < k:
            break  # no certified progress at this k: converged
        k_history.append(cond)
        if k - cond <= k_tol:
            break
        prob_eqc.k.value = cond
    # max_outer >= 1 (checked above), and the first step either raised or kept a certified map
    assert res is not None and best_U is not None
    fmap.set(best_U, reanchor=False)
    cert = certify_map(fmap, [("bcd", best_k * (1 + 1e-12))], rtol=rtol)
    e_final = float(fmap.U.ravel() @ (fmap.dirichlet_hessian @ fmap.U.ravel()))
    if e_final >= 0.99 * budget:
        log_warning = (f"eqc: the Dirichlet budget is active at the end (energy {e_final:.4g} of {budget:.4g}); "
                       "the distortion may fall further with a larger energy_budget.")
        warnings.warn(log_warning, RuntimeWarning, stacklevel=2)
    dist = cert.distortion
    status = CERTIFIED if cert.ok and cert.flips == 0 else BOUND_VIOLATED
    extra = {"k0": k0, "k_history": k_history, "tau_history": tau_history,
             "k_monotone": bool(np.all(np.diff(k_history) <= 1e-9)), "final_k": best_k,
             "fraction_within_5pct_of_max_distortion": float(np.mean(dist >= 0.95 * dist.max())),
             "fraction_within_1pct_of_max_distortion": float(np.mean(dist >= 0.99 * dist.max())),
             "dirichlet_min": e_min, "dirichlet_budget": budget,
             "dirichlet_final": e_final,
             "budget_active": bool(e_final >= 0.99 * budget),
             "outer_iterations": len(k_history), "n_iterations": sum(1 for r in log.rows if r.get("phase") == "main")}
    return MapResult(app="quasiconformal", V=V, T=T, U=fmap.U, certificate=cert, status=status,
                     objective=best_k, solver=res.solver, solver_version=res.solver_version, iterations=log.rows,
                     extra=extra, total_time=time.perf_counter() - t_start)
