"""What a backend is: something that solves the convex problem of one iteration."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import cvxpy as cp

    from singval.lowering.rewrite import Rewriter

__all__ = ["Backend", "Capabilities", "Session", "StepInfo"]


@dataclass(frozen=True)
class Capabilities:
    """What a backend can do, declared by the backend; the loop asks this, never the backend's name.

    Attributes
    ----------
    phase1 : bool
        It has a phase-I of its own (slacks on the ``sigma_min`` LMIs, ``Session.solve(phase1=True)``).
        A session may still hand a given problem's phase-I to another backend: the loop asks
        :meth:`Session.phase1_solver`.
    warm_start : bool
        Its sessions start each solve from the previous one's state when asked (``warm_start=True``).
    first_order : bool
        A first-order method: objective and constraints hold only to about its tolerance (see
        :meth:`Backend.bound_margin`); an interior-point solver is not.
    polish_solver : str or None
        The accurate solver that polishes this backend's result under ``polish="auto"`` at preset ``"high"``.
    rescue_solver : str or None
        The accurate solver that redoes a step the loop did not accept (an ``optimal_inaccurate`` point
        that breaks the bounds; see ``gives_up_infeasible``).
    gives_up_infeasible : bool
        Its ``infeasible_inaccurate`` means it stopped (an iteration cap with a large primal residual),
        not that the problem is infeasible: from a start that meets the bounds the loop redoes that step
        with ``rescue_solver`` instead of going to phase-I.
    rescue_max_elements : int or None
        ``rescue_solver`` redoes steps only of problems with at most this many elements (matrices in the
        largest singular-value atom); None: of every size. Above it the loop resumes the step (``resumes``),
        else goes back to the last point that met the bounds.
    resumes : bool
        Its sessions can continue a solve that stopped at its iteration cap from where it stopped
        (:meth:`Session.resume`, same anchors); the loop does so once for a rejected step that
        ``rescue_solver`` does not take.
    """

    phase1: bool = True
    warm_start: bool = False
    first_order: bool = False
    polish_solver: str | None = None
    rescue_solver: str | None = None
    gives_up_infeasible: bool = False
    rescue_max_elements: int | None = None
    resumes: bool = False


@dataclass
class StepInfo:
    """Timings and status of one convex solve.

    Attributes
    ----------
    status : str
        CVXPY's status string (``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"``, ...).
    objective : float
        Objective of the solved (rewritten) convex problem.
    rewrite_time, compile_time, solve_time : float
        Seconds: expanding atoms and anchors; CVXPY's compilation; the solver
        call (wall time around it, solver set-up included).
    solver_time : float or None
        The solver's own reported solve time.
    setup_time : float or None
        The solver's own reported set-up time (e.g. SCS's factorisation).
    iterations : int or None
        Solver iterations.
    """

    status: str
    objective: float
    rewrite_time: float = 0.0
    compile_time: float = 0.0
    solve_time: float = 0.0
    solver_time: float | None = None
    setup_time: float | None = None
    iterations: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)


class Session(ABC):
    """Per-run state of a backend (warm starts, factorisations, compiled problems)."""

    @abstractmethod
    def solve(self, phase1: bool = False) -> StepInfo:
        """Solve the convex problem for the anchors' current values; set the variables' values."""

    def phase1_solver(self) -> str | None:
        """``None`` when this session solves phase-I itself, else the backend the loop should solve it with.

        The loop then opens one session of that backend (default preset) on the same rewriter for phase-I.
        """
        return None

    def resume(self) -> StepInfo:
        """Continue the last solve from where it stopped, for the anchors' current values (those it used).

        Only for backends that declare ``Capabilities.resumes``; the variables must still hold the last
        solve's point.
        """
        raise NotImplementedError(f"{type(self).__name__} does not resume a solve (Capabilities.resumes)")


class Backend(ABC):
    """A solver singval can drive. Subclasses register with :func:`singval.solvers.register_backend`."""

    name: str = ""
    #: what this backend can do (:class:`Capabilities`); subclasses declare theirs
    capabilities: Capabilities = Capabilities()

    @abstractmethod
    def version(self) -> str:
        """Version string of the underlying solver."""

    @abstractmethod
    def probe(self) -> str | None:
        """``None`` when a tiny solve succeeds here, else the reason it is not usable."""

    def objective_scale(self, n_cones: int) -> float:
        """Default factor on the objective for a problem with ``n_cones`` singular-value matrices."""
        return 1.0

    def bound_margin(self, options: Mapping[str, Any]) -> float:
        """Relative margin by which singular-value bounds should be tightened for this solver.

        A first-order solver (``capabilities.first_order``) meets its constraints only to about its
        tolerance, so a bound it returns can be broken by that much when certified by SVD; tightening the
        bound by this margin makes the certificate hold. 0 for solvers accurate to far below the
        certification tolerance (interior point).

        Parameters
        ----------
        options : mapping
            The solver options of the solve (a preset's, with the caller's overrides).
        """
        return 0.0

    def supports(self, problem: cp.Problem) -> bool:
        """Whether this backend can take ``problem`` at all (a structure-exploiting backend checks it)."""
        return True

    @abstractmethod
    def session(self, rewriter: Rewriter, options: dict[str, Any], *, warm_start: bool = True,
                verbose: bool = False) -> Session:
        """Start a session solving ``rewriter``'s problem with solver ``options``."""
