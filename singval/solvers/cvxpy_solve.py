"""One solve of a compiled CVXPY problem and its :class:`~singval.solvers.base.StepInfo`: the step that
:class:`~singval.solvers.cvxpy_backend.CvxpySession` (compile per solve) and
:class:`~singval.solvers.direct.DirectSession` (compile once) share."""

from __future__ import annotations

import time
import warnings
from typing import Any

import cvxpy as cp
import numpy as np

from singval.errors import SolverError
from singval.solvers.base import StepInfo

__all__ = ["solve_compiled", "step_info"]


def solve_compiled(prob: cp.Problem, data: dict[str, Any], chain: Any, inverse: Any, solver: str,
                   options: dict[str, Any], cache: dict[str, Any], *, warm_start: bool, verbose: bool) -> float:
    """Solve ``data`` (compiled from ``prob`` by ``chain``) and unpack the solution into ``prob``.

    ``cache`` is ``prob._solver_cache`` (SCS keeps its warm start there). Returns ``time.perf_counter()``
    right after the solver returned (before unpacking). A CVXPY ``SolverError`` becomes singval's.
    """
    prob._solver_cache = cache
    try:
        raw = chain.solve_via_data(prob, data, warm_start=warm_start, verbose=verbose, solver_opts=options)
        t_solved = time.perf_counter()
        with warnings.catch_warnings():
            # "Solution may be inaccurate": the status says so, and the loop reports it
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.unpack_results(raw, chain, inverse)
    except cp.error.SolverError as exc:
        raise SolverError(f"{solver} failed: {exc}", solver=solver, status=str(exc)) from exc
    return t_solved


def step_info(prob: cp.Problem, objective_scale: float, **times: Any) -> StepInfo:
    """The :class:`StepInfo` of the solved ``prob``: its status, its objective divided by ``objective_scale``
    (NaN when it has none), the solver's own statistics, and ``times`` (the timing fields, ``extra``)."""
    stats = prob.solver_stats
    value = prob.value
    return StepInfo(
        status=str(prob.status),
        objective=float(value) / objective_scale if value is not None and np.isfinite(value) else float("nan"),
        solver_time=getattr(stats, "solve_time", None),
        setup_time=getattr(stats, "setup_time", None),
        iterations=getattr(stats, "num_iters", None),
        **times,
    )
