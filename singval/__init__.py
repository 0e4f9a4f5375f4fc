"""singval: control singular values with semidefinite programming.

The method of Kovalsky, Aigerman, Basri and Lipman, "Controlling Singular
Values with Semidefinite Programming" (SIGGRAPH 2014), on CVXPY:
``sigma_max(A) <= Γ`` as an LMI, ``sigma_min(A) >= γ`` through an anchored
convex piece ``R·C_γ``, and :func:`solve`, the re-anchoring loop.

The names below are loaded on first use (PEP 562): ``import singval`` alone does not import CVXPY,
so the command line and the config layer start in a fraction of the time (decision in
docs/architecture.md). ``problem.solve(method="singval")`` is registered when CVXPY is imported.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from singval.solve_method import register_when_imported as _register_when_imported

if TYPE_CHECKING:  # what type checkers and the docs (griffe) read; at run time __getattr__ loads them
    from singval import errors
    from singval.atoms import Anchor, sigma_max, sigma_min
    from singval.iterate import Result, problem_anchors, solve
    from singval.metrics import Certificate, certify
    from singval.rotations import polar, project_to_rotations
    from singval.view import show

__version__ = "0.1.0"

__all__ = ["Anchor", "sigma_max", "sigma_min", "solve", "problem_anchors", "Result", "certify", "Certificate", "polar",
           "project_to_rotations", "show", "errors", "__version__"]

#: public name -> the module it is loaded from (the same pairs as the TYPE_CHECKING imports above)
_LAZY = {
    "Anchor": "singval.atoms", "sigma_max": "singval.atoms", "sigma_min": "singval.atoms",
    "solve": "singval.iterate", "problem_anchors": "singval.iterate", "Result": "singval.iterate",
    "certify": "singval.metrics", "Certificate": "singval.metrics",
    "polar": "singval.rotations", "project_to_rotations": "singval.rotations",
    "show": "singval.view", "errors": "singval.errors",
}


def __getattr__(name: str) -> Any:
    """Load a public name on first use (PEP 562) and keep it in the module's namespace."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'singval' has no attribute {name!r}")
    loaded = importlib.import_module(module)
    value = loaded if name == module.rpartition(".")[2] else getattr(loaded, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


_register_when_imported()
