"""Backends that go through CVXPY's conic solvers (SCS, Clarabel, MOSEK, ...)."""

from __future__ import annotations

import time
import warnings
from importlib import metadata
from typing import Any

import cvxpy as cp
import numpy as np

from singval.errors import SolverError
from singval.lowering.rewrite import Rewriter
from singval.solvers.base import Backend, Capabilities, Session, StepInfo

__all__ = ["CvxpyBackend", "CvxpySession", "sdp_capable_cvxpy_solvers"]

#: CVXPY solvers that are first-order methods (accurate to about their eps) and that take a warm start
_FIRST_ORDER = {"SCS"}
_WARM_START = {"SCS"}

_DIST_NAMES = {"SCS": "scs", "CLARABEL": "clarabel", "MOSEK": "Mosek", "CVXOPT": "cvxopt", "SDPA": "sdpa-python",
               "COPT": "coptpy", "SCIP": "PySCIPOpt"}


def sdp_capable_cvxpy_solvers() -> list[str]:
    """Names of the installed CVXPY solvers that accept PSD cones."""
    from cvxpy.constraints import PSD, SvecPSD
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC

    names = []
    for name in cp.installed_solvers():
        solver = SOLVER_MAP_CONIC.get(name)
        supported = getattr(solver, "SUPPORTED_CONSTRAINTS", [])
        if solver is not None and (PSD in supported or SvecPSD in supported):
            names.append(name)
    return names


class CvxpySession(Session):
    """Rewrite, compile and solve through CVXPY, carrying SCS warm starts across iterations."""

    def __init__(self, rewriter: Rewriter, solver: str, options: dict[str, Any], *, warm_start: bool,
                 verbose: bool) -> None:
        self.rewriter = rewriter
        self.solver = solver
        self.options = dict(options)
        self.warm_start = warm_start
        self.verbose = verbose
        self._caches: dict[bool, dict[str, Any]] = {False: {}, True: {}}

    def solve(self, phase1: bool = False) -> StepInfo:
        t0 = time.perf_counter()
        prob = self.rewriter.rewrite(phase1=phase1)
        t1 = time.perf_counter()
        try:
            data, chain, inverse = prob.get_problem_data(
                self.solver, canon_backend="SCIPY", verbose=False, solver_opts=self.options)
        except cp.error.SolverError as exc:  # pragma: no cover - depends on the installed solver
            raise SolverError(f"{self.solver} cannot take this problem: {exc}", solver=self.solver) from exc
        t2 = time.perf_counter()
        prob._solver_cache = self._caches[phase1]
        try:
            raw = chain.solve_via_data(prob, data, warm_start=self.warm_start, verbose=self.verbose,
                                       solver_opts=self.options)
            t3 = time.perf_counter()
            with warnings.catch_warnings():
                # "Solution may be inaccurate": the status says so, and the loop reports it
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                prob.unpack_results(raw, chain, inverse)
        except cp.error.SolverError as exc:
            raise SolverError(f"{self.solver} failed: {exc}", solver=self.solver, status=str(exc)) from exc
        stats = prob.solver_stats
        value = prob.value
        scale = self.rewriter.objective_scale
        return StepInfo(
            status=str(prob.status),
            objective=float(value) / scale if value is not None and np.isfinite(value) else float("nan"),
            rewrite_time=t1 - t0,
            compile_time=t2 - t1,
            solve_time=t3 - t2,
            solver_time=getattr(stats, "solve_time", None),
            setup_time=getattr(stats, "setup_time", None),
            iterations=getattr(stats, "num_iters", None),
        )


class CvxpyBackend(Backend):
    """One CVXPY conic solver (``name`` as CVXPY spells it)."""

    def __init__(self, name: str) -> None:
        self.name = name.upper()
        self.capabilities = Capabilities(phase1=True, warm_start=self.name in _WARM_START,
                                         first_order=self.name in _FIRST_ORDER)

    def version(self) -> str:
        dist = _DIST_NAMES.get(self.name, self.name.lower())
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "unknown"

    def probe(self) -> str | None:
        if self.name not in cp.installed_solvers():
            return "not installed"
        t = cp.Variable()
        prob = cp.Problem(cp.Minimize(t), [cp.bmat([[t, 1.0], [1.0, t]]) >> 0])
        try:
            prob.solve(solver=self.name)
        except Exception as exc:  # any failure makes the solver unusable here
            return f"a tiny SDP failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        if prob.status != cp.OPTIMAL or prob.value is None or abs(prob.value - 1.0) > 1e-3:
            return f"a tiny SDP returned status {prob.status!r}, value {prob.value}"
        return None

    def objective_scale(self, n_cones: int) -> float:
        """SCS converges ~10x faster when the objective is scaled by the number of cones.

        Energies use volumes normalised to sum 1, so the objective is tiny against the
        LMIs' entries; measured on the bcd bar (2,016 tets, eps 1e-4): 4,725 SCS
        iterations unscaled, 400-525 with a factor of 100..20,000 (docs/architecture.md).
        """
        return float(max(1, n_cones)) if self.name == "SCS" else 1.0

    def session(self, rewriter: Rewriter, options: dict[str, Any], *, warm_start: bool = True,
                verbose: bool = False) -> CvxpySession:
        return CvxpySession(rewriter, self.name, options, warm_start=warm_start, verbose=verbose)
