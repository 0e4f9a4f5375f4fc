"""Exceptions raised by singval.

Every error says what was wrong, where, and how to fix it. All derive from
:class:`SingvalError`, so ``except singval.errors.SingvalError`` catches any
of them; the ones about bad arguments also derive from :class:`ValueError`.
"""

from __future__ import annotations


class SingvalError(Exception):
    """Base class of every singval error."""


class ShapeError(SingvalError, ValueError):
    """An expression or array has the wrong shape (e.g. non-square matrices)."""


class BoundError(SingvalError, ValueError):
    """A singular-value bound is invalid (negative, NaN, ...)."""


class ParameterValueError(SingvalError, ValueError):
    """A parameter or anchor holds no value, or a non-finite one."""


class InfeasibleError(SingvalError):
    """Phase-I could not find a point satisfying the singular-value bounds.

    Attributes
    ----------
    slack : float
        The smallest total slack phase-I reached (0 would be feasible).
    solver : str or None
        The solver that found the problem infeasible.
    """

    def __init__(self, message: str, slack: float | None = None, solver: str | None = None) -> None:
        super().__init__(message)
        self.slack = slack
        self.solver = solver


class SolverError(SingvalError):
    """A solver failed, or is unknown or unusable.

    Attributes
    ----------
    solver : str or None
        The solver's name.
    status : str or None
        The solver's own status text, when it returned one.
    """

    def __init__(self, message: str, solver: str | None = None, status: str | None = None) -> None:
        super().__init__(message)
        self.solver = solver
        self.status = status


class MeshError(SingvalError, ValueError):
    """A mesh is malformed: bad coordinates or indices, degenerate or inverted elements."""


class ConfigError(SingvalError, ValueError):
    """A configuration file or value is invalid."""


class OutputError(SingvalError, OSError):
    """An output folder cannot be written (read-only or full file system, no permission); nothing partial
    is left and earlier results are untouched."""
