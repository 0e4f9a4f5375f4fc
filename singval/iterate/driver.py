"""One solve of the loop: solve, re-anchor, record; the convergence test."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import cvxpy as cp
import numpy as np

from singval.iterate.points import anchored_values, reanchor, step_size
from singval.iterate.result import IterationRecord
from singval.lowering.rewrite import Rewriter
from singval.progressbar import ProgressBar
from singval.solvers.base import Session, StepInfo

__all__ = ["Driver", "OK", "INFEASIBLE", "Callback"]

log = logging.getLogger("singval")

OK = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
INFEASIBLE = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)

#: called with every record; returning ``True`` after a main iteration stops the loop
Callback = Callable[[IterationRecord], bool | None]


class Driver:
    """What every phase shares: the problem, its rewriter, the current session, the records.

    Parameters
    ----------
    problem : cvxpy.Problem
    rewriter : Rewriter
    session : Session
        The main backend's session (the polish step replaces it).
    callback : callable or None
    tol : float
        Relative objective decrease below which the loop has converged.
    step_tol : float or None
        Also converged when the anchored expressions moved by at most this (Frobenius, per matrix).
    solver_name : str
        The main backend's name (for messages).
    bar : ProgressBar, optional
        Advanced once per solve (a tqdm bar in Jupyter, else a no-op).
    """

    def __init__(self, problem: cp.Problem, rewriter: Rewriter, session: Session, callback: Callback | None,
                 tol: float, step_tol: float | None, solver_name: str, bar: ProgressBar | None = None) -> None:
        self.problem = problem
        self.rewriter = rewriter
        self.session = session
        self.callback = callback
        self.tol = tol
        self.step_tol = step_tol
        self.solver_name = solver_name
        self.records: list[IterationRecord] = []
        self.bar = bar or ProgressBar(None, "", progress=False)
        self.stop_requested = False
        self.prev_values: dict[int, np.ndarray] | None = anchored_values(rewriter)

    def one(self, phase: str, index: int, first_main: bool = False,
            session: Session | None = None, session_call: str = "solve") -> tuple[StepInfo, IterationRecord]:
        """Solve once with ``session`` (default the current one), re-anchor if it solved, record it.

        ``session_call="resume"``: continue the session's last solve instead (``Session.resume``).
        """
        ses = session or self.session
        info = ses.resume() if session_call == "resume" else ses.solve(phase1=(phase == "phase1"))
        if first_main and info.status in INFEASIBLE:
            phase = "start"  # an infeasible first solve: the loop goes to phase-I
        t0 = time.perf_counter()
        step = None
        if info.status in OK:
            values = anchored_values(self.rewriter)
            step = step_size(self.prev_values, values)
            reanchor(self.rewriter, values)
            self.prev_values = values
        rec = IterationRecord(
            index=index, phase=phase, objective=info.objective, status=info.status, step=step,
            rewrite_time=info.rewrite_time, compile_time=info.compile_time, solve_time=info.solve_time,
            reanchor_time=time.perf_counter() - t0, solver_time=info.solver_time, setup_time=info.setup_time,
            solver_iterations=info.iterations,
        )
        self.records.append(rec)
        self.bar.update(desc=f"singval {self.solver_name} {phase}", objective=info.objective, status=info.status)
        log.info("%s %d: %s objective %.8g (step %s, compile %.2fs, solve %.2fs)", phase, index, info.status,
                 info.objective, "-" if step is None else f"{step:.3g}", info.compile_time, info.solve_time)
        self.stop_requested = bool(self.callback(rec)) if self.callback is not None else False
        return info, rec

    def converged(self, prev_obj: float | None, obj: float, step: float | None) -> bool:
        """The objective decreased by at most ``tol`` (relative), or the step is at most ``step_tol``."""
        if prev_obj is not None and abs(prev_obj - obj) <= self.tol * max(1.0, abs(obj)):
            return True
        return self.step_tol is not None and step is not None and step <= self.step_tol
