"""Bounded-distortion deformation (paper §6.1, Figure 2): an energy, handle constraints and a
singular-value constraint on a tet (or planar triangle) mesh → a certified map."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from singval.apps.common import IterationLog, certify_map, harmonic_like_solve, stack_handles
from singval.apps.handles import Handle
from singval.apps.result import BOUND_VIOLATED, CERTIFIED, MapResult
from singval.constraints import bcd, bi, bsi, positions
from singval.energies import ENERGIES, positional
from singval.errors import BoundError, SingvalError
from singval.iterate import solve
from singval.iterate.phase1 import Phase1Mode
from singval.maps import SimplicialMap
from singval.names import Constraint, values
from singval.options import CERTIFY, DEFORMATION, DEFORMATION_LOOP, SOLVER
from singval.options.mesh_apps import Init
from singval.solvers.presets import resolve_preset

__all__ = ["deform", "ENERGY_NAMES", "CONSTRAINT_NAMES"]

ENERGY_NAMES = tuple(ENERGIES)
CONSTRAINT_NAMES = values(Constraint)


def _energy(fmap: SimplicialMap, name: str) -> cp.Expression:
    if name not in ENERGIES:
        raise SingvalError(f"Unknown energy {name!r}; use one of {', '.join(ENERGY_NAMES)}.")
    return ENERGIES[name](fmap)


def _constraints(fmap: SimplicialMap, specs: Sequence[tuple[str, float]]) -> tuple[list, dict]:
    cons, extra = [], {}
    for name, k in specs:
        if name not in CONSTRAINT_NAMES:
            raise SingvalError(f"Unknown constraint {name!r}; use one of {', '.join(CONSTRAINT_NAMES)}.")
        if k is None or not np.isfinite(k) or k < 1:
            raise BoundError(f"{name}: the bound k must be a finite number >= 1; got {k}.")
        if name == "bcd":
            cons += bcd(fmap, k)
        elif name == "bi":
            cons += bi(fmap, k)
        else:
            scale = bsi(fmap, k)
            cons += scale.constraints
            extra["bsi_scale"] = scale.s
    return cons, extra


def _as_specs(constraint, k) -> list[tuple[str, float]]:
    if constraint is None:
        return []
    if isinstance(constraint, str):
        return [(constraint, k)]
    return [(str(c), float(v)) for c, v in constraint]


def initial_map(V, T, idx, tgt, init: Init | ArrayLike, *, solver, log: IterationLog | None,
                max_iters: int = 30, preset: str = "default") -> np.ndarray:
    """The starting map: rest positions, unconstrained AAAP (one sparse solve), or unconstrained ARAP
    started from AAAP's frames (the paper's initialisation chain, ``paper/setups.md``)."""
    V = np.asarray(V, dtype=float)
    n, d = V.shape
    if not isinstance(init, str):
        U0 = np.asarray(init, dtype=float)
        if U0.shape != V.shape:
            raise SingvalError(f"init map has shape {U0.shape}; expected {V.shape}.")
        return U0
    if init == "rest":
        return V.copy()
    if init not in ("aaap", "arap"):
        raise SingvalError(f"Unknown init {init!r}; use rest, aaap, arap or an (n, d) array.")
    fmap = SimplicialMap(V, T)
    t0 = time.perf_counter()
    U = harmonic_like_solve(fmap.aaap_hessian, idx, tgt, n, d, fallback=V)
    if log is not None:
        A = fmap.differentials(U)
        s = np.linalg.svd(A, compute_uv=False)
        log.add(phase="init-aaap", index=0, objective=float(U.ravel() @ (fmap.aaap_hessian @ U.ravel())),
                status="optimal", solve_time=time.perf_counter() - t0, max_distortion=float(np.max(s[:, 0] / s[:, -1])),
                flips=int(np.sum(np.linalg.det(A) < 0)))
    if init == "aaap":
        return U
    fmap.set(U)
    prob = cp.Problem(cp.Minimize(_energy(fmap, "arap")), positions(fmap, idx, tgt) if len(idx) else [])
    sub = IterationLog(fmap, log.progress if log is not None else None, phase="init-arap")
    solve(prob, solver=solver, max_iters=max_iters, preset=preset, callback=sub)
    if log is not None:
        log.rows.extend(sub.rows)
    return fmap.U


def deform(
    V: ArrayLike,
    T: ArrayLike,
    handles: Sequence[Handle],
    *,
    energy: str = DEFORMATION.energy,
    constraint: str | Sequence[tuple[str, float]] | None = None,
    k: float | None = None,
    init: Init | ArrayLike = DEFORMATION.init,
    soft_handles: float | None = None,
    solver: str | None = SOLVER.name,
    solver_options: dict | None = None,
    max_iters: int = DEFORMATION_LOOP.max_iters,
    tol: float | None = DEFORMATION_LOOP.tol,
    preset: str = SOLVER.tolerance,
    phase1: Phase1Mode = DEFORMATION_LOOP.phase1,
    rtol: float = CERTIFY.rtol,
    progress: Callable[[dict], None] | None = None,
    tolerance: str | None = None,
) -> MapResult:
    """Deform a mesh: minimise ``energy`` subject to handles and a singular-value ``constraint``.

    Parameters
    ----------
    V : array_like, shape (n, d)
        Rest positions (validated mesh, positively oriented elements).
    T : array_like, shape (m, d+1)
    handles : sequence of Handle
        Vertices and their targets (hard constraints unless ``soft_handles``).
    energy : {"arap", "aaap", "dirichlet", "lscm", "l1cm"}
    constraint : {"bi", "bsi", "bcd"}, or a sequence of ``(name, k)`` pairs, or None
    k : float, >= 1
        The bound of a single named ``constraint``.
    init : {"rest", "aaap", "arap"} or array (n, d)
        Starting map; the anchors start at its polar rotations.
    soft_handles : float, optional
        Weight of a positional energy replacing the hard handle constraints.
    solver, solver_options, max_iters, tol, preset, phase1
        Passed to :func:`singval.solve`.
    tolerance : str, optional
        Deprecated name of ``preset``.
    rtol : float
        Relative tolerance of the certificate.
    progress : callable, optional
        Called with a dict per solve (phase, objective, max_distortion, flips, times).

    Returns
    -------
    MapResult
        ``status`` is ``"certified"`` when the final positions satisfy the bound
        (SVD, within ``rtol``) with no flipped element, else ``"bound_violated"``.
    """
    t_start = time.perf_counter()
    preset = resolve_preset(preset, tolerance, "deform")
    V = np.asarray(V, dtype=float)
    T = np.asarray(T, dtype=np.int64)
    n, d = V.shape
    idx, tgt = stack_handles(handles, n, d)
    fmap0 = SimplicialMap(V, T)
    log = IterationLog(fmap0, progress)
    U0 = initial_map(V, T, idx, tgt, init, solver=solver, log=log, preset=preset)
    fmap = SimplicialMap(V, T, U0=U0)
    log.fmap = fmap
    objective = _energy(fmap, energy)
    specs = _as_specs(constraint, k)
    cons, extra_vars = _constraints(fmap, specs)
    if len(idx):
        if soft_handles is not None:
            objective = objective + positional(fmap, idx, tgt, weight=float(soft_handles))
        else:
            cons = cons + positions(fmap, idx, tgt)
    prob = cp.Problem(cp.Minimize(objective), cons)
    res = solve(prob, solver=solver, max_iters=max_iters, tol=tol, preset=preset, phase1=phase1,
                callback=log, solver_options=solver_options)
    cert = certify_map(fmap, specs, rtol=rtol)
    status = CERTIFIED if cert.ok and (not specs or cert.flips == 0) else BOUND_VIOLATED
    extra = {"energy": energy, "constraints": [{"type": c, "k": v} for c, v in specs],
             "init": init if isinstance(init, str) else "array",
             "loop_status": res.status, "phase1_slack": res.phase1_slack, "monotone": res.monotone,
             "n_iterations": res.n_iterations}
    if "bsi_scale" in extra_vars and extra_vars["bsi_scale"].value is not None:
        extra["bsi_scale"] = float(extra_vars["bsi_scale"].value)
    dist = cert.distortion
    extra["fraction_within_5pct_of_max_distortion"] = float(np.mean(dist >= 0.95 * dist.max()))
    return MapResult(app="deformation", V=V, T=T, U=fmap.U, certificate=cert, status=status,
                     objective=res.objective, solver=res.solver, solver_version=res.solver_version,
                     iterations=log.rows, extra=extra, total_time=time.perf_counter() - t_start)
