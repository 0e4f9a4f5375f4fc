"""``SINGVAL_ADMM``: the structure-exploiting backend, registered like SCS or Clarabel."""

from __future__ import annotations

from importlib import metadata

from singval.iterate.rewrite import Rewriter
from singval.solvers.admm.extract import extract
from singval.solvers.admm.solver import AdmmOptions, AdmmSolver
from singval.solvers.base import Backend, Session, StepInfo

__all__ = ["AdmmBackend", "AdmmSession", "NAME"]

NAME = "SINGVAL_ADMM"
_OPTION_NAMES = set(AdmmOptions.__dataclass_fields__)


class AdmmSession(Session):
    """ADMM state kept across re-anchoring iterations; phase-I goes to a conic solver.

    Phase-I (slacks on the σmin LMIs) is not in the ADMM's structure; it is solved
    through CVXPY with ``phase1_solver`` (Clarabel by default), and the ADMM restarts
    from the repaired map.
    """

    def __init__(self, rewriter: Rewriter, options: dict, *, verbose: bool = False) -> None:
        opts = dict(options)
        self.phase1_solver = str(opts.pop("phase1_solver", "CLARABEL")).upper()
        unknown = set(opts) - _OPTION_NAMES
        if unknown:
            from singval.errors import SolverError

            raise SolverError(f"Unknown SINGVAL_ADMM option(s) {sorted(unknown)}; known: "
                              f"{sorted(_OPTION_NAMES | {'phase1_solver'})}.", solver=NAME)
        self.rewriter = rewriter
        self.structure = extract(rewriter.problem)
        self.admm = AdmmSolver(self.structure, AdmmOptions(**opts))
        self.verbose = verbose
        self._fallback = None

    def solve(self, phase1: bool = False) -> StepInfo:
        if phase1:
            if self._fallback is None:
                from singval.solvers.presets import preset_options
                from singval.solvers.registry import get_backend

                backend = get_backend(self.phase1_solver)
                self._fallback = backend.session(self.rewriter, preset_options(backend.name, "default"),
                                                 verbose=self.verbose)
            return self._fallback.solve(phase1=True)
        stats = self.admm.solve()
        return StepInfo(status=stats["status"], objective=stats["objective"], solve_time=stats["time"],
                        solver_time=stats["time"], iterations=stats["iterations"],
                        extra={k: stats[k] for k in ("primal_residual", "dual_residual", "rho")})


class AdmmBackend(Backend):
    """Consensus ADMM on the tagged structure of singval's simplicial-map problems."""

    name = NAME

    def version(self) -> str:
        try:
            return metadata.version("singval")
        except metadata.PackageNotFoundError:  # running from a source tree
            return "source"

    def probe(self) -> str | None:
        return None  # numpy and scipy only

    def session(self, rewriter: Rewriter, options: dict, *, warm_start: bool = True,
                verbose: bool = False) -> AdmmSession:
        return AdmmSession(rewriter, options, verbose=verbose)
