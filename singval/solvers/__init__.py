"""Solver backends: the registry, tolerance presets, and the CVXPY conic backends."""

from singval.solvers.base import Backend, Session, StepInfo
from singval.solvers.presets import PRESETS, preset_options
from singval.solvers.registry import (
    default_solver,
    get_backend,
    register_backend,
    solver_version,
    unusable_solvers,
    usable_solvers,
)

__all__ = ["Backend", "Session", "StepInfo", "PRESETS", "preset_options", "default_solver", "get_backend",
           "register_backend", "solver_version", "unusable_solvers", "usable_solvers"]
