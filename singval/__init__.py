"""singval: control singular values with semidefinite programming.

The method of Kovalsky, Aigerman, Basri and Lipman, "Controlling Singular
Values with Semidefinite Programming" (SIGGRAPH 2014), on CVXPY:
``sigma_max(A) <= Γ`` as an LMI, ``sigma_min(A) >= γ`` through an anchored
convex piece ``R·C_γ``, and :func:`solve`, the re-anchoring loop.
"""

import cvxpy as _cp
from cvxpy.problems.problem import SolverStats as _SolverStats

from singval import errors
from singval.atoms import Anchor, sigma_max, sigma_min
from singval.iterate import Result, problem_anchors, solve
from singval.metrics import Certificate, certify
from singval.rotations import polar, project_to_rotations
from singval.view import show

__version__ = "0.1.0"

__all__ = ["Anchor", "sigma_max", "sigma_min", "solve", "problem_anchors", "Result", "certify", "Certificate", "polar",
           "project_to_rotations", "show", "errors", "__version__"]


def _solve_method(problem: _cp.Problem, *args: object, **kwargs: object) -> float:
    """``problem.solve(method="singval", ...)``: :func:`singval.solve`, returning the value as CVXPY does.

    Sets ``problem.status``, ``problem.value`` and the variables' values; the full :class:`Result` is
    ``problem.solver_stats.extra_stats["singval"]`` (also ``problem.singval_result``).
    """
    result = solve(problem, *args, **kwargs)  # type: ignore[arg-type]
    problem._solver_stats = _SolverStats(solver_name=result.solver, solve_time=result.total_time,
                                         num_iters=result.n_iterations, extra_stats={"singval": result})
    problem.singval_result = result  # type: ignore[attr-defined]  # a documented extra attribute
    return result.objective


_cp.Problem.register_solve("singval", _solve_method)
