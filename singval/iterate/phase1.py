"""Phase-I: repair infeasible anchors by minimising slacks on the ``sigma_min`` LMIs (decision 5).

The rules it owns: when it has succeeded (total slack at most its target), when it has stalled
(:data:`PHASE1_STALL_WINDOW`, :data:`PHASE1_STALL_DECREASE`), resuming towards a smaller slack when
the main problem is still infeasible after it (:data:`PHASE1_RESUMES`), keeping its last point for a
caller that only needs feasibility, and raising :class:`~singval.errors.InfeasibleError` with the
slack reached.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Literal

import numpy as np

from singval import interrupts
from singval.atoms.sigma_min import SigmaMin
from singval.errors import InfeasibleError, SolverError
from singval.iterate.driver import OK, Driver
from singval.iterate.points import Point, restore, snapshot
from singval.names import Phase1Mode as Phase1Name
from singval.solvers.base import Session

__all__ = ["Phase1", "Phase1Mode", "PHASE1_STALL_WINDOW", "PHASE1_STALL_DECREASE", "PHASE1_RESUMES",
           "PHASE1_RESUME_FACTOR"]

log = logging.getLogger("singval")

#: when phase-I runs: a :class:`singval.names.Phase1Mode` member or its plain string (config values are plain)
Phase1Mode = Literal["auto", "always", "never"] | Phase1Name

#: phase-I counts as stalled when its slack fell by less than this fraction over this many iterations
#: (measured on the decimated bunny at k = 20: 0.0284 -> 0.0274 -> ... -> 0.0180 over 25 solves of a
#: region, where a larger region then took it to 0.0094 in one)
PHASE1_STALL_WINDOW = 3
PHASE1_STALL_DECREASE = 0.05

#: times phase-I is resumed (towards a slack this factor times smaller) when the main problem is still
#: infeasible after it: its default target (``tol`` per slack entry, summed) can leave a few tets a little
#: outside the bound (the bunny's repair regions: slack 1.5e-3 against a target of 3.4e-3, then infeasible)
PHASE1_RESUMES = 3
PHASE1_RESUME_FACTOR = 1e-3


def _stalled(history: list[float], tol: float) -> bool:
    """The slack stopped decreasing: by at most ``tol`` (relative) in one solve, or too little over the window."""
    if len(history) > 1 and history[-2] - history[-1] <= tol * max(1.0, abs(history[-1])):
        return True
    return (len(history) > PHASE1_STALL_WINDOW
            and history[-1] > (1.0 - PHASE1_STALL_DECREASE) * history[-1 - PHASE1_STALL_WINDOW])


class Phase1:
    """Phase-I of one :func:`~singval.solve` call: its state (slack reached, last point, resumptions).

    Parameters
    ----------
    driver : Driver
    mode : {"auto", "always", "never"}
    max_iters : int
        Most solves per phase-I run.
    tol : float
        Target total slack.
    session_factory : callable
        Returns the session that solves phase-I (the main one, or one of the backend's
        ``phase1_solver`` when it has no phase-I); called once, at the first phase-I solve.
    """

    def __init__(self, driver: Driver, mode: Phase1Mode, max_iters: int, tol: float,
                 session_factory: Callable[[], Session]) -> None:
        self.driver = driver
        self.mode = mode
        self.max_iters = max_iters
        self.tol = tol
        self._factory = session_factory
        self._session: Session | None = None
        self.has_min = any(isinstance(a, SigmaMin) for a in driver.rewriter.atoms)
        self.slack: float | None = None
        self.point: Point | None = None  # left in the variables if the main problem still fails after it
        self.resumes = 0

    # ------------------------------------------------------------------ rules
    def may_retry(self) -> bool:
        """Whether an infeasible (or failed) first main solve may go to phase-I (again)."""
        if self.mode == "never" or not self.has_min:
            return False
        return self.slack is None or (self.slack > 0 and self.resumes < PHASE1_RESUMES)

    def give_up(self) -> None:
        """Leave phase-I's last point in the variables before an error is raised."""
        if self.point is not None:
            restore(self.driver.problem, self.point)

    def after_infeasible(self, status: str) -> None:
        """The first main solve was infeasible: run (or resume) phase-I, or raise ``InfeasibleError``."""
        if not self.may_retry():
            self.give_up()
            raise InfeasibleError(
                f"The convex problem is {status} with the initial anchors"
                + ("" if self.has_min else " (and has no sigma_min terms to relax)")
                + ("" if self.slack is None else f" (after phase-I reached total slack {self.slack:.3g})")
                + "; use phase1='auto' or start from a feasible map.", slack=self.slack,
                solver=self.driver.solver_name)
        if self.slack is not None:
            # phase-I stopped at a small positive slack that the main problem cannot absorb:
            # carry on from its anchors towards a much smaller slack
            log.info("main problem still %s after phase-I (slack %.3g): resuming phase-I", status, self.slack)
        self.run()

    # -------------------------------------------------------------------- run
    def run(self) -> None:
        """Phase-I, or (after one that ran) its resumption towards a smaller slack."""
        if self.slack is not None:
            self.resumes += 1
            self.tol = min(self.tol, self.slack) * PHASE1_RESUME_FACTOR
            log.info("resuming phase-I towards total slack %.3g", self.tol)
        self.slack = self._iterate()
        self.point = snapshot(self.driver.problem)

    def _session_for_phase1(self) -> Session:
        if self._session is None:
            self._session = self._factory()
        return self._session

    def _iterate(self) -> float:
        """Minimise the σmin slacks with re-anchoring until they vanish; return the slack reached."""
        d = self.driver
        name = d.solver_name
        if not d.rewriter.slacks and not self.has_min:
            raise InfeasibleError("The problem is infeasible and has no sigma_min terms to relax: "
                                  "check the other constraints (bounds, positions).", slack=None, solver=name)
        best = np.inf
        history: list[float] = []
        for it in range(self.max_iters):
            interrupts.checkpoint()
            try:
                info, _ = d.one("phase1", it, session=self._session_for_phase1())
            except SolverError as exc:
                if not np.isfinite(best):
                    raise
                # the anchors stay those of the last phase-I iterate that solved
                raise InfeasibleError(
                    f"Phase-I stopped at total slack {best:.3g} > {self.tol:g}: {name} failed in phase-I "
                    f"iteration {it} ({exc}).", slack=float(best), solver=name) from exc
            if info.status not in OK:
                raise InfeasibleError(
                    f"Phase-I failed (solver status {info.status!r}): the constraints other than sigma_min bounds "
                    "cannot be met together.", slack=None if not np.isfinite(best) else best, solver=name)
            best = min(best, info.objective)
            if info.objective <= self.tol:
                return info.objective
            history.append(info.objective)
            if _stalled(history, d.tol):
                break
        raise InfeasibleError(
            f"Phase-I stopped at total slack {best:.3g} > {self.tol:g}: no anchors found that make the "
            "sigma_min bounds feasible; loosen the bounds or start from a better map.", slack=float(best),
            solver=name)
