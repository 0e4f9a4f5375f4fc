"""``SINGVAL_ADMM``: the structure-exploiting backend, registered like SCS or Clarabel."""

from __future__ import annotations

from importlib import metadata
from typing import TYPE_CHECKING, Any

from singval.errors import SolverError
from singval.lowering.rewrite import Rewriter
from singval.solvers.admm.extract import extract
from singval.solvers.admm.phase1 import AdmmPhase1
from singval.solvers.admm.solver import AdmmOptions, AdmmSolver
from singval.solvers.base import Backend, Capabilities, Session, StepInfo

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["AdmmBackend", "AdmmSession", "NAME"]

NAME = "SINGVAL_ADMM"
_OPTION_NAMES = set(AdmmOptions.__dataclass_fields__)


#: below this many elements phase-I goes to Clarabel when ``phase1_solver="auto"`` (docs/architecture.md
#: decision 17). 0: the ADMM's phase-I at every size. Measured per regional phase-I of the cube repair
#: (benchmarks/results/phase1_crossover.md, frog-brain and frog-lung, 37-3,087 tets, load 8.3-8.5): Clarabel
#: 18x slower (median) under 250 tets, 31-57x at 250-4k tets, slower on every region; whole repairs 1.6-4.5 s
#: with the ADMM vs 3.4-21 s. (It was 10,000, from one 3,917-tet bunny region where Clarabel reached a lower slack.)
PHASE1_ADMM_MIN_ELEMENTS = 0
#: above this many elements a step the loop rejects is not redone with Clarabel (``Capabilities.rescue_max_elements``)
#: but resumed in the ADMM (docs/architecture.md decision 16). Measured Clarabel redos of one parameterisation step:
#: 15-23 s at 4.6k-6k tets, 110 s at 13.8k (airplane); at 25.7k (frog-heart) over 15 min, stopped.
RESCUE_CONIC_MAX_ELEMENTS = 15_000
#: a resumed solve's primal tolerance is ``eps_rel`` divided by this (measured: frog-liver's 30k-tet repair region,
#: resumed at the same eps_rel, stopped "optimal" after 4.5 s with its map still 1.5e-3 over the bound)
RESUME_EPS_FACTOR = 100.0
_SESSION_OPTIONS = {"phase1_solver", "phase1_admm_iters", "phase1_min_elements"}


class AdmmSession(Session):
    """ADMM state kept across re-anchoring iterations, for the main problem and for phase-I.

    Phase-I (slacks on the σmin LMIs) runs in the ADMM too (:mod:`.phase1`) when ``phase1_solver`` is
    ``"auto"`` (the default; Clarabel for eqc and below ``phase1_min_elements`` elements, default
    :data:`PHASE1_ADMM_MIN_ELEMENTS`) or ``"SINGVAL_ADMM"``; otherwise :meth:`phase1_solver` names the
    conic solver (Clarabel, or the one given) and the loop solves phase-I with it through CVXPY.
    ``phase1_admm_iters``: ADMM iterations per phase-I solve.
    """

    def __init__(self, rewriter: Rewriter, options: dict[str, Any], *, verbose: bool = False) -> None:
        opts = dict(options)
        self.phase1_min_elements = int(opts.pop("phase1_min_elements", PHASE1_ADMM_MIN_ELEMENTS))
        self.phase1_choice = str(opts.pop("phase1_solver", "auto")).upper()
        self.phase1_admm_iters = int(opts.pop("phase1_admm_iters", 1500))
        unknown = set(opts) - _OPTION_NAMES
        if unknown:
            raise SolverError(f"Unknown SINGVAL_ADMM option(s) {sorted(unknown)}; known: "
                              f"{sorted(_OPTION_NAMES | _SESSION_OPTIONS)}.", solver=NAME)
        self.rewriter = rewriter
        self.structure = extract(rewriter.problem)
        self.options = AdmmOptions(**opts)
        self.admm = AdmmSolver(self.structure, self.options)
        self.verbose = verbose
        self._phase1: AdmmPhase1 | None = None

    def _phase1_in_admm(self) -> bool:
        bound = self.structure.bound
        eqc = bound is not None and bound.kind == "eqc"
        if self.phase1_choice == NAME:
            return not eqc
        return self.phase1_choice == "AUTO" and not eqc and self.admm.m >= self.phase1_min_elements

    def phase1_solver(self) -> str | None:
        """None when phase-I runs in the ADMM, else the conic solver the loop should solve it with."""
        if self._phase1_in_admm():
            return None
        return "CLARABEL" if self.phase1_choice in ("AUTO", NAME) else self.phase1_choice

    def solve(self, phase1: bool = False) -> StepInfo:
        if phase1 and self._phase1_in_admm():
            if self._phase1 is None:
                self._phase1 = AdmmPhase1(self.structure, self.options, max_iters=self.phase1_admm_iters)
            stats = self._phase1.solve()
            return StepInfo(status=stats["status"], objective=stats["objective"], solve_time=stats["time"],
                            solver_time=stats["time"], iterations=stats["iterations"],
                            extra={k: stats[k] for k in ("primal_residual", "dual_residual", "rho", "violating")})
        if phase1:
            raise SolverError(f"This SINGVAL_ADMM session hands phase-I to {self.phase1_solver()} "
                              "(Session.phase1_solver); the loop solves it there.", solver=NAME)
        stats = self.admm.solve()
        return StepInfo(status=stats["status"], objective=stats["objective"], solve_time=stats["time"],
                        solver_time=stats["time"], iterations=stats["iterations"],
                        extra={k: stats[k] for k in ("primal_residual", "dual_residual", "rho", "inexact")})

    def resume(self) -> StepInfo:
        """Continue the last main solve (``max_iters`` more iterations) at ``eps_rel / RESUME_EPS_FACTOR``: the ADMM
        keeps its iterates and duals while the variable holds the map it returned, so this is the same solve, not
        a restart, with a stopping test that its three SVD-check tightenings cannot pass as loosely as before."""
        eps_rel = self.options.eps_rel
        self.options.eps_rel = eps_rel / RESUME_EPS_FACTOR
        try:
            return self.solve()
        finally:
            self.options.eps_rel = eps_rel


class AdmmBackend(Backend):
    """Consensus ADMM on the tagged structure of singval's simplicial-map problems."""

    name = NAME
    capabilities = Capabilities(phase1=True, warm_start=True, first_order=True, polish_solver="CLARABEL",
                                rescue_solver="CLARABEL", gives_up_infeasible=True,
                                rescue_max_elements=RESCUE_CONIC_MAX_ELEMENTS, resumes=True)

    def supports(self, problem: cp.Problem) -> bool:
        """Whether ``problem`` has the tagged structure the ADMM solves (:func:`~.extract.extract` succeeds)."""
        try:
            extract(problem)
        except SolverError:
            return False
        return True

    def version(self) -> str:
        try:
            return metadata.version("singval")
        except metadata.PackageNotFoundError:  # running from a source tree
            return "source"

    def probe(self) -> str | None:
        return None  # numpy and scipy only

    def session(self, rewriter: Rewriter, options: dict[str, Any], *, warm_start: bool = True,
                verbose: bool = False) -> AdmmSession:
        return AdmmSession(rewriter, options, verbose=verbose)
