"""The main phase: re-anchored solves until converged, and the rules that accept or reject an iterate.

Rules it owns (decisions 5, 16):

* the first solve infeasible (or the solver failing on it): phase-I repairs the anchors, then retry;
* the backend giving up (``gives_up_infeasible``) on its first solve from a start that meets the
  bounds: step back to the start and redo the step with the rescue solver;
* a later solve that fails: keep the last accepted iterate (status ``"stalled"``);
* an ``optimal_inaccurate`` point that breaks the bounds: step back to the last point that met them
  and redo the step with the rescue solver, if any;
* with a first-order backend that tightens its bounds (``guard``), every step's map is checked by SVD: one
  that misses is redone once at a tighter eps (:mod:`singval.iterate.first_order`), then as above;
* otherwise accept; stop when converged, when the callback asks, or when there are no anchors.
"""

from __future__ import annotations

import logging

import cvxpy as cp

from singval.errors import SolverError
from singval.iterate.driver import INFEASIBLE, OK, Driver
from singval.iterate.first_order import FirstOrderGuard
from singval.iterate.phase1 import Phase1
from singval.iterate.points import Point, breaks_bounds, fallback_point, go_back, snapshot
from singval.iterate.rescue import step_back
from singval.iterate.result import IterationRecord
from singval.solvers.base import StepInfo

__all__ = ["MainPhase"]

log = logging.getLogger("singval")

#: what one iteration tells the loop: solve again (same index), go on (next index), or stop
RETRY, NEXT, STOP = "retry", "next", "stop"


class MainPhase:
    """The main re-anchoring iterations of one :func:`~singval.solve` call and where they ended.

    Parameters
    ----------
    driver : Driver
    phase1 : Phase1
        Consulted when the first solve is infeasible or fails.
    max_iters : int
    rescue : str or None
        The solver that redoes a rejected step (None: just step back).
    gives_up_infeasible : bool
        The backend's ``infeasible_inaccurate`` means it stopped, not that the problem is infeasible.

    Attributes
    ----------
    status : str
        ``"converged"``, ``"max_iters"``, ``"stopped"`` or ``"stalled"``.
    message : str
    good : dict or None
        The last accepted point.
    polished : bool
        A rescue solver already took the last step.
    monotone : bool
        The objective never increased by more than ``10 tol`` (relative).
    index : int
        The last main iteration.
    """

    def __init__(self, driver: Driver, phase1: Phase1, max_iters: int, rescue: str | None,
                 gives_up_infeasible: bool, guard: FirstOrderGuard | None = None) -> None:
        self.driver = driver
        self.guard = guard  # a first-order backend's steps are checked by SVD (decision 29)
        self.phase1 = phase1
        self.max_iters = max_iters
        self.rescue = rescue
        self.gives_up_infeasible = gives_up_infeasible
        self.status, self.message = "max_iters", ""
        self.prev_obj: float | None = None
        self.start: Point = snapshot(driver.problem)
        self.good: Point | None = None
        self.polished = False
        self.monotone = True
        self.index = 0

    def run(self) -> None:
        """Iterate until a rule stops the phase or ``max_iters`` main solves."""
        while self.index < self.max_iters:
            solved = self._solve()
            if solved is None:
                continue  # phase-I repaired the anchors: retry
            if self._judge(*solved) == STOP:
                return

    # ------------------------------------------------------------------ steps
    def _solve(self) -> tuple[StepInfo, IterationRecord] | None:
        if self.guard is not None:
            self.guard.remember(self.driver.rewriter)
        try:
            return self.driver.one("main", self.index, first_main=self.good is None)
        except SolverError as exc:
            # A solver that fails outright on the first solve usually met an infeasible problem
            # (interior-point methods can stall instead of certifying infeasibility): repair the
            # anchors with phase-I, then retry; otherwise report the failure.
            if self.good is not None or not self.phase1.may_retry():
                self.phase1.give_up()
                raise
            log.warning("first solve failed (%s); %s phase-I", exc,
                        "trying" if self.phase1.slack is None else "resuming")
            self.phase1.run()
            return None

    def _judge(self, info: StepInfo, rec: IterationRecord) -> str:
        if self.good is None:
            first = self._judge_first(info)
            if first is not None:
                return first
        if info.status not in OK:
            go_back(self.driver.problem, self.driver.rewriter, self.good)  # type: ignore[arg-type]
            self.status = "stalled"
            self.message = (f"iteration {self.index}: {self.driver.solver_name} returned {info.status!r}; "
                            "kept the last good iterate")
            log.warning(self.message)
            return STOP
        if self.guard is not None:
            info, missed = self.guard.check(self.driver, self.index, info)  # a missing step is redone tighter once
            if missed and self._rejected_inaccurate():
                return STOP
        elif info.status == cp.OPTIMAL_INACCURATE and self._rejected_inaccurate():
            return STOP
        return self._accept(info, rec)

    def _judge_first(self, info: StepInfo) -> str | None:
        """Rules for the first main solve (no accepted iterate yet); None when it is an ordinary one."""
        d = self.driver
        if (info.status == cp.INFEASIBLE_INACCURATE and self.gives_up_infeasible
                and fallback_point(d.problem, d.rewriter, None, self.start) is not None):
            # the backend gave up (iteration cap, primal residual large) although the starting point meets the
            # bounds, so the problem is feasible: take this step with an accurate solver instead (measured:
            # the decimated bunny's f_init stage, whose repaired start has tets 10^3 smaller than the rest)
            self._step_back(self.start, f"iteration {self.index}: {d.solver_name} reported {info.status!r} from a "
                                        "start that meets the bounds; redid the step")
            return STOP
        if info.status in INFEASIBLE:
            self.phase1.after_infeasible(info.status)
            return RETRY  # retry the main problem from the repaired anchors
        if info.status not in OK:
            raise SolverError(f"{d.solver_name} returned status {info.status!r} on the first solve.",
                              solver=d.solver_name, status=info.status)
        return None

    def _rejected_inaccurate(self) -> bool:
        """An inaccurate point that breaks the bounds is no improvement: step back to the last one that met them."""
        d = self.driver
        violation = breaks_bounds(d.problem, d.rewriter)
        fallback = fallback_point(d.problem, d.rewriter, self.good, self.start) if violation is not None else None
        if fallback is None:
            return False
        # e.g. a first-order method at its iteration limit; the rescue solver takes that step once more
        self._step_back(fallback, f"iteration {self.index}: {d.solver_name} returned an inaccurate point violating "
                                  f"the bounds by {violation:.3g}; kept the last iterate that met them")
        return True

    def _step_back(self, point: Point, message: str) -> None:
        self.status, self.polished = "stalled", self.rescue is not None
        self.message = step_back(self.driver, point, self.rescue, self.index, message)

    def _accept(self, info: StepInfo, rec: IterationRecord) -> str:
        d = self.driver
        self.good = snapshot(d.problem)
        prev = self.prev_obj
        if prev is not None and info.objective > prev + 10 * d.tol * max(1.0, abs(prev)):
            self.monotone = False
            log.warning("objective increased from %.10g to %.10g at iteration %d (solver inaccuracy?)",
                        prev, info.objective, self.index)
        if d.converged(prev, info.objective, rec.step):
            self.status = "converged"
            return STOP
        if d.stop_requested:
            self.status = "stopped"
            self.message = f"the callback asked to stop after iteration {self.index}"
            return STOP
        if not d.rewriter.anchors:
            self.status, self.message = "converged", "no anchors: one convex solve"
            return STOP
        self.prev_obj = info.objective
        self.index += 1
        return NEXT
