"""What a backend is: something that solves the convex problem of one iteration."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from singval.lowering.rewrite import Rewriter

__all__ = ["Backend", "Session", "StepInfo"]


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
    extra: dict = field(default_factory=dict)


class Session(ABC):
    """Per-run state of a backend (warm starts, factorisations, compiled problems)."""

    @abstractmethod
    def solve(self, phase1: bool = False) -> StepInfo:
        """Solve the convex problem for the anchors' current values; set the variables' values."""


class Backend(ABC):
    """A solver singval can drive. Subclasses register with :func:`singval.solvers.register_backend`."""

    name: str = ""

    @abstractmethod
    def version(self) -> str:
        """Version string of the underlying solver."""

    @abstractmethod
    def probe(self) -> str | None:
        """``None`` when a tiny solve succeeds here, else the reason it is not usable."""

    def objective_scale(self, n_cones: int) -> float:
        """Default factor on the objective for a problem with ``n_cones`` singular-value matrices."""
        return 1.0

    @abstractmethod
    def session(self, rewriter: Rewriter, options: dict, *, warm_start: bool = True, verbose: bool = False) -> Session:
        """Start a session solving ``rewriter``'s problem with solver ``options``."""
