"""The main phase: re-anchored solves until converged, and the rules that accept or reject an iterate.

Rules it owns (decisions 5, 16):

* the first solve infeasible (or the solver failing on it): phase-I repairs the anchors, then retry;
* the backend giving up (``gives_up_infeasible``) on its first solve from a start that meets the
  bounds: step back to the start and redo the step with the rescue solver (else resume it in the backend,
  ``Capabilities.resumes``, else stay at the start);
* a later solve that fails: keep the last accepted iterate (status ``"stalled"``);
* an ``optimal_inaccurate`` point that breaks the bounds (per element, :func:`~singval.iterate.points.breaks_bounds`):
  step back to the last point that met them (an accepted iterate, or the start) and redo the step with the
  rescue solver, if any (the backend declares one and the size it takes: ``rescue_max_elements``); without one,
  resume the step once in a backend that ``resumes`` and keep it if it meets them, else step back; with no
  point that met them (the start broke them too) keep it and say so in the message;
* with a first-order backend that tightens its bounds (``guard``), every step's map is checked by SVD: one
  that misses is redone once at a tighter eps (:mod:`singval.iterate.first_order`), then as above;
* otherwise accept; stop when converged, when the callback asks, or when there are no anchors.
"""

from __future__ import annotations

import logging

import cvxpy as cp
import numpy as np

from singval import interrupts
from singval.errors import SolverError
from singval.iterate.driver import INFEASIBLE, OK, Driver
from singval.iterate.first_order import FirstOrderGuard, anchor_values
from singval.iterate.phase1 import Phase1
from singval.iterate.points import Point, breaks_bounds, fallback_point, go_back, snapshot
from singval.iterate.rescue import resume, step_back
from singval.iterate.result import IterationRecord
from singval.solvers.base import StepInfo

__all__ = ["MainPhase"]

log = logging.getLogger("singval")

#: what one iteration tells the loop: solve again (same index), go on (next index), or stop
RETRY, NEXT, STOP = "retry", "next", "stop"

#: the current point's bound verdict is not known yet
UNJUDGED = "unjudged"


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
    guard : FirstOrderGuard, optional
        Checks a first-order backend's steps by SVD.
    resumes : bool
        The backend can continue a capped solve (``Capabilities.resumes``): a rejected step that no rescue
        solver takes is resumed once before the loop steps back.
    first_order : bool
        The backend is a first-order method (``Capabilities.first_order``): a step it calls optimal is judged by
        SVD too (without a ``guard``, which does that for backends with a bound margin).

    Attributes
    ----------
    status : str
        ``"converged"``, ``"max_iters"``, ``"stopped"`` or ``"stalled"``.
    message : str
    good : dict or None
        The last accepted point.
    certified : dict or None
        The last accepted point that met the bounds (checked by SVD when accepted); ``certified_at`` names it.
    polished : bool
        A rescue solver already took the last step.
    monotone : bool
        The objective never increased by more than ``10 tol`` (relative).
    index : int
        The last main iteration.
    """

    def __init__(self, driver: Driver, phase1: Phase1, max_iters: int, rescue: str | None,
                 gives_up_infeasible: bool, guard: FirstOrderGuard | None = None, resumes: bool = False,
                 first_order: bool = False) -> None:
        self.driver = driver
        self.guard = guard  # a first-order backend's steps are checked by SVD (decision 29)
        self.phase1 = phase1
        self.max_iters = max_iters
        self.rescue = rescue
        self.gives_up_infeasible = gives_up_infeasible
        self.resumes = resumes  # the backend can continue a capped solve (Capabilities.resumes)
        self.first_order = first_order  # every step's map is checked by SVD (Capabilities.first_order)
        self.before: list[np.ndarray] = []
        self.status, self.message = "max_iters", ""
        self.prev_obj: float | None = None
        self.start: Point = snapshot(driver.problem)
        self.good: Point | None = None
        self.certified: Point | None = None
        self.certified_at = ""
        self.polished = False
        self.monotone = True
        self.index = 0

    def run(self) -> None:
        """Iterate until a rule stops the phase or ``max_iters`` main solves."""
        while self.index < self.max_iters:
            interrupts.checkpoint()  # a Ctrl-C that Python dropped (in a finaliser) still stops the loop
            solved = self._solve()
            if solved is None:
                continue  # phase-I repaired the anchors: retry
            if self._judge(*solved) == STOP:
                return

    # ------------------------------------------------------------------ steps
    def _solve(self) -> tuple[StepInfo, IterationRecord] | None:
        if self.guard is not None:
            self.guard.remember(self.driver.rewriter)
        if self.resumes:
            self.before = anchor_values(self.driver.rewriter)  # a resumed step continues from these anchors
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
            if self._gave_up(info):
                step = self._gave_up_step()
                if step is None:
                    return STOP
                info, rec = step
            else:
                first = self._judge_first(info)
                if first is not None:
                    return first
        if info.status not in OK:
            go_back(self.driver.problem, self.driver.rewriter, self.good)  # type: ignore[arg-type]
            self.status = "stalled"
            self.message = (f"iteration {self.index}: {self.driver.solver_name} returned {info.status!r}; "
                            f"kept the last accepted iterate (iteration {self.index - 1})")
            log.warning(self.message)
            return STOP
        missed = info.status == cp.OPTIMAL_INACCURATE
        judged: float | None | str = UNJUDGED
        if self.guard is not None:
            info, missed = self.guard.check(self.driver, self.index, info)  # a missing step is redone tighter once
        elif self.first_order and not missed:
            # a first-order method's "optimal" map can still break the bounds (SINGVAL_ADMM stops after three
            # tightenings of its SVD check: frog-liver's 30k-tet repair region, 1.5e-3 over): judged as inaccurate
            judged = breaks_bounds(self.driver.problem, self.driver.rewriter)
            missed = judged is not None
        if missed:
            kept = self._inaccurate(info, rec)
            if kept is None:
                return STOP
            info, rec = kept
            judged = UNJUDGED  # the point may have changed (resumed)
        return self._accept(info, rec, judged)

    def _gave_up(self, info: StepInfo) -> bool:
        """The backend gave up (``gives_up_infeasible``) on the first solve from a start that meets the bounds."""
        d = self.driver
        return (info.status == cp.INFEASIBLE_INACCURATE and self.gives_up_infeasible
                and fallback_point(d.problem, d.rewriter, None, self.start) is not None)

    def _gave_up_step(self) -> tuple[StepInfo, IterationRecord] | None:
        """After :meth:`_gave_up`: the problem is feasible (the start meets the bounds), so take this step another way.

        With a rescue solver, redo it there (measured: the decimated bunny's f_init stage, whose repaired start
        has tets 10^3 smaller than the rest); else resume it in the backend, if it can; else go back to the start.
        None when the phase stops there.
        """
        d = self.driver
        what = (f"iteration {self.index}: {d.solver_name} reported 'infeasible_inaccurate' from a start that meets "
                "the bounds")
        if self.rescue is None:
            resumed = self._resume()
            if resumed is not None:
                self._note(f"{what}; resumed the step, which met them")
                return resumed
        how = "redid the step" if self.rescue is not None else (
            "went back to the start" + (" (resuming the step did not meet them)" if self.resumes else ""))
        self._step_back(self.start, f"{what}; {how}")
        return None

    def _judge_first(self, info: StepInfo) -> str | None:
        """Rules for the first main solve (no accepted iterate yet); None when it is an ordinary one."""
        d = self.driver
        if info.status in INFEASIBLE:
            self.phase1.after_infeasible(info.status)
            return RETRY  # retry the main problem from the repaired anchors
        if info.status not in OK:
            raise SolverError(f"{d.solver_name} returned status {info.status!r} on the first solve.",
                              solver=d.solver_name, status=info.status)
        return None

    def _inaccurate(self, info: StepInfo, rec: IterationRecord) -> tuple[StepInfo, IterationRecord] | None:
        """An inaccurate point that breaks the bounds is no improvement.

        Returns the step to accept: this one when it meets the bounds, or when no earlier point did (the
        message says so; the caller's certificate of the final point then fails loudly if it still breaks them),
        or the step resumed in the backend (``Capabilities.resumes``, when no rescue solver takes it) if that
        meets them. Otherwise goes back to the last point that met them (the rescue solver redoing the step from
        there, if any) and returns None.
        """
        d = self.driver
        violation = breaks_bounds(d.problem, d.rewriter)
        if violation is None:
            return info, rec
        fallback, label = self._fallback()
        what = (f"iteration {self.index}: {d.solver_name} returned a point ({info.status}) violating the bounds by "
                f"{violation:.3g} (relative)")
        if fallback is None:
            self._note(f"{what}; no earlier point met them (the start broke them too), so it was kept")
            return info, rec
        if self.rescue is None and self.resumes:
            resumed = self._resume()
            if resumed is not None:
                self._note(f"{what}; resumed the step, which met them")
                return resumed
            what += "; resuming the step did not meet them either"
        # e.g. a first-order method at its iteration limit; the rescue solver takes that step once more
        self._step_back(fallback, f"{what}; went back to {label}, the last point that met them")
        return None

    def _resume(self) -> tuple[StepInfo, IterationRecord] | None:
        """The step resumed in the backend (once) if it declares ``resumes`` and the result meets the bounds."""
        if not self.resumes or not self.before:
            return None
        return resume(self.driver, self.before, self.index)

    def _note(self, note: str) -> None:
        self.message = note if not self.message else f"{self.message}; {note}"
        log.warning(note)

    def _fallback(self) -> tuple[Point | None, str]:
        """The last accepted point that met the bounds, else the start if it meets them, else None; and its name."""
        if self.certified is not None:
            return self.certified, self.certified_at
        d = self.driver
        start = fallback_point(d.problem, d.rewriter, None, self.start)
        return start, "the start"

    def _step_back(self, point: Point, message: str) -> None:
        self.status, self.polished = "stalled", self.rescue is not None
        self.good = point  # what a later polish falls back to
        self.message = step_back(self.driver, point, self.rescue, self.index, message)

    def _accept(self, info: StepInfo, rec: IterationRecord, judged: float | None | str = UNJUDGED) -> str:
        """Accept the current point; ``judged`` is its :func:`breaks_bounds` verdict when already taken (at 972,000
        tets one verdict costs 1.6 s: the atoms' values, their SVDs and the content keys), else :data:`UNJUDGED`."""
        d = self.driver
        self.good = snapshot(d.problem)
        if (breaks_bounds(d.problem, d.rewriter) if judged == UNJUDGED else judged) is None:
            self.certified, self.certified_at = self.good, f"iteration {self.index}"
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
