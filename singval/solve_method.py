"""``problem.solve(method="singval", ...)``: :func:`singval.solve` as a CVXPY solve method.

``import singval`` does not import CVXPY (it costs ~1 s), so the method is registered when CVXPY is
first imported: at once if it already is, else by a one-shot import hook (:func:`register_when_imported`).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # importlib.abc costs ~20 ms at start-up; the hook only needs the protocol's methods
    from importlib.abc import Loader
    from importlib.machinery import ModuleSpec

__all__ = ["register", "register_when_imported", "solve_method"]


def solve_method(problem: Any, *args: object, **kwargs: object) -> float:
    """``problem.solve(method="singval", ...)``: :func:`singval.solve`, returning the value as CVXPY does.

    Sets ``problem.status``, ``problem.value`` and the variables' values; the full :class:`Result` is
    ``problem.solver_stats.extra_stats["singval"]`` (also ``problem.singval_result``).
    """
    from cvxpy.problems.problem import SolverStats

    from singval.iterate import solve

    result = solve(problem, *args, **kwargs)  # type: ignore[arg-type]
    problem._solver_stats = SolverStats(solver_name=result.solver, solve_time=result.total_time,
                                        num_iters=result.n_iterations, extra_stats={"singval": result})
    problem.singval_result = result  # a documented extra attribute
    return result.objective


def register(cvxpy: ModuleType) -> None:
    """Register :func:`solve_method` as ``"singval"`` on ``cvxpy.Problem`` (idempotent)."""
    cvxpy.Problem.register_solve("singval", solve_method)


class _Loader:
    """Wraps CVXPY's own loader: runs it, then registers the method."""

    def __init__(self, inner: Loader) -> None:
        self._inner = inner

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        return self._inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        module.__loader__ = self._inner  # CVXPY's modules see their own loader (tracebacks, inspect)
        if module.__spec__ is not None:
            module.__spec__.loader = self._inner
        self._inner.exec_module(module)
        register(module)


class _Hook:
    """Finds nothing itself: on ``cvxpy``'s import it wraps the real finder's loader, then leaves ``sys.meta_path``."""

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None,
                  ) -> ModuleSpec | None:
        if fullname != "cvxpy":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        for finder in list(sys.meta_path):
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find is not None else None
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _Loader(spec.loader)  # type: ignore[assignment]  # a Loader by protocol
                return spec
        return None


def register_when_imported() -> None:
    """Register the method now if CVXPY is imported, else when it is (one hook in ``sys.meta_path``)."""
    if "cvxpy" in sys.modules:
        register(sys.modules["cvxpy"])
    elif not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())
