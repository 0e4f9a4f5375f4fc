"""Backends that go through CVXPY's conic solvers (SCS, Clarabel, MOSEK, ...)."""

from __future__ import annotations

import os
import sys
import time
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from functools import cache
from importlib import metadata
from typing import Any

import cvxpy as cp
import numpy as np

from singval.errors import SolverError
from singval.lowering.rewrite import Rewriter
from singval.solvers.base import Backend, Capabilities, Session, StepInfo
from singval.solvers.cvxpy_solve import solve_compiled, step_info

__all__ = ["CvxpyBackend", "CvxpySession", "sdp_capable_cvxpy_solvers"]

#: CVXPY solvers that are first-order methods (accurate to about their eps) and that take a warm start
_FIRST_ORDER = {"SCS"}
_WARM_START = {"SCS"}

_DIST_NAMES = {"SCS": "scs", "CLARABEL": "clarabel", "MOSEK": "Mosek", "CVXOPT": "cvxopt", "SDPA": "sdpa-python",
               "COPT": "coptpy", "SCIP": "PySCIPOpt"}


@cache
def sdp_capable_cvxpy_solvers() -> tuple[str, ...]:
    """Names of the installed CVXPY solvers that accept PSD cones (cached per process).

    ``cp.installed_solvers()`` tries to import every solver CVXPY knows; a failed import is not cached
    by Python, so asking on every ``solve`` cost ~25 ms (2,000 import-path look-ups) on the small
    rotation problems.
    """
    from cvxpy.constraints import PSD, SvecPSD
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC

    names = []
    for name in cp.installed_solvers():
        solver = SOLVER_MAP_CONIC.get(name)
        supported = getattr(solver, "SUPPORTED_CONSTRAINTS", [])
        if solver is not None and (PSD in supported or SvecPSD in supported):
            names.append(name)
    return tuple(names)


@contextmanager
def _c_output_silenced() -> Iterator[None]:
    """Silence file descriptors 1 and 2 (SDPA's C++ prints "Strange behavior : primal < dual" on the probe)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


@cache
def _dist_version(dist: str) -> str:
    """Installed version of distribution ``dist`` (cached: reading package metadata cost ~1 ms per solve)."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "unknown"


def full_matrix_psd(solver: str) -> bool:
    """Whether CVXPY hands ``solver`` PSD arguments as full matrices (CVXOPT, SDPA; not SCS, Clarabel).

    Two things then go wrong with singval's LMIs in cvxpy 1.9.3 (measured): such a solver reads one
    triangle, so ``X >> 0`` on a non-symmetric ``X`` is not the symmetric part's constraint (``min tr X``
    s.t. ``X >> 0``, ``X01 = 1``, ``X10 = −1``: 0 with SCS/Clarabel, 2 with CVXOPT/SDPA); and a batched
    ``(m, n, n)`` PSD constraint reaches it with the matrices' entries interleaved (column-major over the
    stack), so a 2-matrix σ-bound problem came out below Clarabel's optimum (2.95 vs 5.32).
    :func:`per_matrix_psd` restates the problem for these solvers.
    """
    from cvxpy.constraints import PSD
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC

    cls = SOLVER_MAP_CONIC.get(solver.upper())
    return cls is not None and getattr(cls, "PSD_TRIANGLE_KIND", None) is None and PSD in getattr(
        cls, "SUPPORTED_CONSTRAINTS", [])


def per_matrix_psd(prob: cp.Problem) -> cp.Problem:
    """``prob`` with every batched PSD constraint split into one symmetric ``(E_j + E_jᵀ)/2 >> 0`` per matrix."""
    from cvxpy.constraints import PSD

    cons = []
    for con in prob.constraints:
        if not isinstance(con, PSD):
            cons.append(con)
            continue
        E = con.args[0]
        n = E.shape[-1]
        stack = cp.reshape(E, (int(np.prod(E.shape[:-2], dtype=int)), n, n), order="C") if E.ndim != 2 else None
        blocks = [E] if stack is None else [stack[j] for j in range(stack.shape[0])]
        cons += [(B + B.T) / 2 >> 0 for B in blocks]
    return cp.Problem(prob.objective, cons)


class CvxpySession(Session):
    """Rewrite, compile and solve through CVXPY, carrying SCS warm starts across iterations."""

    def __init__(self, rewriter: Rewriter, solver: str, options: dict[str, Any], *, warm_start: bool,
                 verbose: bool, margin: float = 0.0) -> None:
        self.rewriter = rewriter
        self.solver = solver
        self.options = dict(options)
        self.warm_start = warm_start
        self.verbose = verbose
        self.margin = float(margin)
        self._caches: dict[bool, dict[str, Any]] = {False: {}, True: {}}
        self._per_matrix = full_matrix_psd(solver)

    def solve(self, phase1: bool = False) -> StepInfo:
        t0 = time.perf_counter()
        prob = self.rewriter.rewrite(phase1=phase1, margin=0.0 if phase1 else self.margin)
        if self._per_matrix:
            prob = per_matrix_psd(prob)
        t1 = time.perf_counter()
        try:
            data, chain, inverse = prob.get_problem_data(
                self.solver, canon_backend="SCIPY", verbose=False, solver_opts=self.options)
        except cp.error.SolverError as exc:  # pragma: no cover - depends on the installed solver
            raise SolverError(f"{self.solver} cannot take this problem: {exc}", solver=self.solver) from exc
        t2 = time.perf_counter()
        t3 = solve_compiled(prob, data, chain, inverse, self.solver, self.options, self._caches[phase1],
                            warm_start=self.warm_start, verbose=self.verbose)
        return step_info(prob, self.rewriter.scale_of(phase1), rewrite_time=t1 - t0, compile_time=t2 - t1,
                         solve_time=t3 - t2)


#: LMI margin of a first-order solve in units of its eps (max of eps_abs, eps_rel). Measured on the bcd
#: bars at eps 1e-5: SCS's maps broke k = 1.5 / 3 by 2e-4 relative without a margin.
FIRST_ORDER_MARGIN = 30.0
#: ... at most this (a loose preset is not distorted by more than 0.1 %: the tighter redo of a missing step,
#: at eps/100, takes over there)
FIRST_ORDER_MARGIN_MAX = 1e-3


class CvxpyBackend(Backend):
    """One CVXPY conic solver (``name`` as CVXPY spells it)."""

    def __init__(self, name: str) -> None:
        self.name = name.upper()
        self.capabilities = Capabilities(phase1=True, warm_start=self.name in _WARM_START,
                                         first_order=self.name in _FIRST_ORDER)

    def version(self) -> str:
        return _dist_version(_DIST_NAMES.get(self.name, self.name.lower()))

    def probe(self) -> str | None:
        if self.name not in sdp_capable_cvxpy_solvers():
            return "not installed"
        t = cp.Variable()
        prob = cp.Problem(cp.Minimize(t), [cp.bmat([[t, 1.0], [1.0, t]]) >> 0])
        try:
            with _c_output_silenced(), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "Solution may be inaccurate" & co.: the status says it
                prob.solve(solver=self.name)
        except Exception as exc:  # any failure makes the solver unusable here
            return f"a tiny SDP failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
        # optimal_inaccurate counts when the value is right: SDPA ends this free-variable SDP at 'pdFEAS'
        # (1 + 1.8e-7) yet solves singval's problems like the others
        accepted = prob.status == cp.OPTIMAL or (prob.status == cp.OPTIMAL_INACCURATE and prob.value is not None
                                                 and abs(prob.value - 1.0) <= 1e-5)
        if not accepted or prob.value is None or abs(prob.value - 1.0) > 1e-3:
            return f"a tiny SDP returned status {prob.status!r}, value {prob.value}"
        return None

    def bound_margin(self, options: Mapping[str, Any]) -> float:
        """LMI margin inside a first-order solve (SCS): :data:`FIRST_ORDER_MARGIN` × its eps (at most
        :data:`FIRST_ORDER_MARGIN_MAX`), else 0.

        Absolute, in σ units (``σmax(A) <= t − δ``, ``sym(Rᵀ A) ⪰ (s + δ) I``): relative for maps of unit scale.
        """
        if not self.capabilities.first_order:
            return 0.0
        eps = max(float(options.get("eps_abs", 1e-4)), float(options.get("eps_rel", 1e-4)))
        return min(FIRST_ORDER_MARGIN * eps, FIRST_ORDER_MARGIN_MAX)

    def objective_scale(self, n_cones: int) -> float:
        """SCS converges ~10x faster when the objective is scaled by the number of cones.

        Energies use volumes normalised to sum 1, so the objective is tiny against the
        LMIs' entries; measured on the bcd bar (2,016 tets, eps 1e-4): 4,725 SCS
        iterations unscaled, 400-525 with a factor of 100..20,000 (docs/architecture.md).
        """
        return float(max(1, n_cones)) if self.name == "SCS" else 1.0

    def session(self, rewriter: Rewriter, options: dict[str, Any], *, warm_start: bool = True,
                verbose: bool = False, margin: float | None = None) -> Session:
        """A :class:`~singval.solvers.direct.DirectSession` (one CVXPY compile, anchored rows assembled per
        solve) for problems with few anchor matrices, else a :class:`CvxpySession` (a compile per solve)."""
        from singval.solvers.direct import DirectSession, direct_supported

        m = self.bound_margin(options) if margin is None else float(margin)

        def compile_per_solve() -> CvxpySession:
            return CvxpySession(rewriter, self.name, options, warm_start=warm_start, verbose=verbose, margin=m)

        if direct_supported(rewriter, self.name):
            return DirectSession(rewriter, self.name, options, warm_start=warm_start, verbose=verbose, margin=m,
                                 fallback=compile_per_solve)
        return compile_per_solve()
