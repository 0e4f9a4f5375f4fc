"""What a singval solve returns: status, per-iteration history, final anchors, certificate."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from singval.display import facts_html, facts_repr

__all__ = ["IterationRecord", "AtomCertificate", "Result"]


@dataclass
class IterationRecord:
    """One solve of the loop.

    Attributes
    ----------
    index : int
        0-based iteration number within its phase.
    phase : str
        ``"phase1"`` (minimising the slacks), ``"main"``, or ``"start"`` (a first
        main solve that was infeasible and sent the loop to phase-I).
    objective : float
        Objective of the convex problem solved in this iteration.
    status : str
        Solver status (CVXPY's string).
    step : float or None
        ``max_j ||A_j^(n) - A_j^(n-1)||_F`` over all anchored expressions (Algorithm 2's test).
    rewrite_time, compile_time, solve_time, reanchor_time : float
        Seconds.
    solver_time, setup_time : float or None
        The solver's own figures.
    solver_iterations : int or None
    """

    index: int
    phase: str
    objective: float
    status: str
    step: float | None
    rewrite_time: float
    compile_time: float
    solve_time: float
    reanchor_time: float
    solver_time: float | None = None
    setup_time: float | None = None
    solver_iterations: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-ready)."""
        return asdict(self)


@dataclass
class AtomCertificate:
    """Singular values of every singval atom's argument at the final point, by numpy SVD.

    Attributes
    ----------
    sigma_max : float
        Largest singular value over all atom arguments.
    sigma_min : float
        Smallest singular value over all atom arguments.
    flips : int
        Matrices with ``det < 0`` among the arguments of ``sigma_min`` atoms.
    max_violation : float
        Largest violation of any constraint of the user's problem, evaluated
        with re-anchored atoms (so ``sigma_min`` is the true σmin where ``det ≥ 0``).
    """

    sigma_max: float
    sigma_min: float
    flips: int
    max_violation: float

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (JSON-ready)."""
        return asdict(self)

    def __repr__(self) -> str:
        return facts_repr("AtomCertificate", self.to_dict())


@dataclass
class Result:
    """Outcome of :func:`singval.solve`.

    Attributes
    ----------
    status : str
        ``"converged"`` (objective decrease below ``tol``), ``"max_iters"``, ``"stopped"`` (by the callback), or
        ``"stalled"`` (a later solve failed; the last good iterate is kept).
    solver : str
    solver_version : str
    objective : float
        Objective of the user's problem at the final point (re-anchored).
    iterations : list of IterationRecord
        Phase-I and main iterations in order.
    anchors : dict
        Anchor name -> final rotation(s), ``(d, d)`` or ``(m, d, d)``.
    certificate : AtomCertificate or None
    phase1_slack : float or None
        Total slack phase-I reached (None when phase-I did not run).
    monotone : bool
        Whether the main-phase objective never increased beyond solver tolerance.
    total_time : float
        Seconds for the whole solve.
    message : str
    """

    status: str
    solver: str
    solver_version: str
    objective: float
    iterations: list[IterationRecord] = field(default_factory=list)
    anchors: dict[str, np.ndarray] = field(default_factory=dict)
    certificate: AtomCertificate | None = None
    phase1_slack: float | None = None
    monotone: bool = True
    total_time: float = 0.0
    message: str = ""

    @property
    def value(self) -> float:
        """Alias of :attr:`objective` (CVXPY's name)."""
        return self.objective

    @property
    def main_iterations(self) -> list[IterationRecord]:
        """Successful solves of the main phase."""
        return [r for r in self.iterations if r.phase == "main" and r.status in ("optimal", "optimal_inaccurate")]

    @property
    def objective_history(self) -> list[float]:
        """Main-phase objective per iteration."""
        return [r.objective for r in self.main_iterations]

    @property
    def n_iterations(self) -> int:
        """Number of main-phase solves."""
        return len(self.main_iterations)

    def totals(self) -> dict[str, float]:
        """Summed rewrite/compile/solve/re-anchor seconds over all iterations."""
        keys = ("rewrite_time", "compile_time", "solve_time", "reanchor_time")
        return {k: float(sum(getattr(r, k) for r in self.iterations)) for k in keys}

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter (scalars and short strings)."""
        c = self.certificate
        n_mats = sum(int(np.prod(np.shape(a)[:-2], dtype=int)) for a in self.anchors.values())
        return {
            "status": self.status, "solver": self.solver, "objective": self.objective,
            "iterations": self.n_iterations, "phase1_slack": self.phase1_slack,
            "sigma_range": None if c is None else f"[{c.sigma_min:.6g}, {c.sigma_max:.6g}]",
            "flips": None if c is None else c.flips,
            "max_violation": None if c is None else c.max_violation,
            "anchors": f"{len(self.anchors)} ({n_mats} matrices)" if self.anchors else None,
            "time": f"{self.total_time:.3g} s", "message": self.message,
        }

    def __repr__(self) -> str:
        return facts_repr("Result", self.facts())

    def _repr_html_(self) -> str:
        return facts_html("singval.Result", self.facts(), self.objective_history)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (anchors left out; they can be large)."""
        return {
            "status": self.status,
            "solver": self.solver,
            "solver_version": self.solver_version,
            "objective": self.objective,
            "n_iterations": self.n_iterations,
            "phase1_slack": self.phase1_slack,
            "monotone": self.monotone,
            "total_time": self.total_time,
            "totals": self.totals(),
            "message": self.message,
            "certificate": None if self.certificate is None else self.certificate.to_dict(),
            "iterations": [r.to_dict() for r in self.iterations],
        }
