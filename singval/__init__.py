"""singval: control singular values with semidefinite programming.

The method of Kovalsky, Aigerman, Basri and Lipman, "Controlling Singular
Values with Semidefinite Programming" (SIGGRAPH 2014), on CVXPY:
``sigma_max(A) <= Γ`` as an LMI, ``sigma_min(A) >= γ`` through an anchored
convex piece ``R·C_γ``, and :func:`solve`, the re-anchoring loop.
"""

from singval import errors
from singval.atoms import Anchor, sigma_max, sigma_min
from singval.iterate import Result, problem_anchors, solve
from singval.metrics import Certificate, certify
from singval.rotations import polar, project_to_rotations

__version__ = "0.1.0"

__all__ = ["Anchor", "sigma_max", "sigma_min", "solve", "problem_anchors", "Result", "certify", "Certificate", "polar",
           "project_to_rotations", "errors", "__version__"]


def _solve_method(problem, *args, **kwargs) -> Result:
    """``problem.solve(method="singval", ...)``: the same as :func:`singval.solve`."""
    return solve(problem, *args, **kwargs)


import cvxpy as _cp  # noqa: E402

_cp.Problem.register_solve("singval", _solve_method)
