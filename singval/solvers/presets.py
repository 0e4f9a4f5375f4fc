"""Tolerance presets ``low`` / ``default`` / ``high`` mapped to each solver's own options."""

from __future__ import annotations

import warnings
from typing import Any, Literal

from singval.errors import SolverError

__all__ = ["Preset", "PRESETS", "LOOP_TOL", "preset_options", "loop_tolerance", "resolve_preset"]

Preset = Literal["low", "default", "high"]

#: solver name -> preset -> options passed to CVXPY's ``solve``.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "SCS": {
        "low": {"eps_abs": 1e-3, "eps_rel": 1e-3, "max_iters": 20_000},
        "default": {"eps_abs": 1e-5, "eps_rel": 1e-5, "max_iters": 100_000},
        "high": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 200_000},
    },
    "CLARABEL": {
        "low": {"tol_gap_abs": 1e-5, "tol_gap_rel": 1e-5, "tol_feas": 1e-5},
        "default": {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8},
        "high": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 400},
    },
    "MOSEK": {
        "low": {"mosek_params": {"MSK_DPAR_INTPNT_CO_TOL_REL_GAP": 1e-5, "MSK_DPAR_INTPNT_CO_TOL_PFEAS": 1e-5}},
        "default": {},
        "high": {"mosek_params": {"MSK_DPAR_INTPNT_CO_TOL_REL_GAP": 1e-10, "MSK_DPAR_INTPNT_CO_TOL_PFEAS": 1e-10}},
    },
    "SINGVAL_ADMM": {
        # inexact_decrease: 1.1x the preset's loop tol (LOOP_TOL), so the loop never stops on an inexact step (it
        # was 10x, then 2x: at 60k tets 10x ended the inexact solves after 11 re-anchorings and 2x after 19, 104 s
        # -> 82 s for the twisted bar, objective 5.8e-7 relative lower; scale.py A/B, quiet machine, load 1.0).
        # 2x -> 1.1x, the same twisted bar in one sitting (load 2.3-3.9): 30k 1,750 -> 1,545 ADMM iterations in all,
        # 60k 1,760 -> 1,555 (54.5 -> 45.5 s), two more re-anchorings, objective 3e-5 relative lower at both
        "low": {"eps_abs": 1e-5, "eps_rel": 1e-3, "eps_dual": 1e-3, "inexact_decrease": 1.1e-4},
        "default": {"eps_abs": 1e-6, "eps_rel": 1e-4, "eps_dual": 1e-4, "inexact_decrease": 1.1e-5},
        "high": {"eps_abs": 1e-8, "eps_rel": 1e-6, "eps_dual": 1e-6, "max_iters": 20_000,
                 "inexact_decrease": 1.1e-7},
    },
    "SDPA": {  # sdpa-python's parameters (SDPA 7 defaults: epsilonStar = epsilonDash = 1e-7, 100 iterations)
        "low": {"epsilonStar": 1e-5, "epsilonDash": 1e-5},
        "default": {},
        "high": {"epsilonStar": 1e-9, "epsilonDash": 1e-9, "maxIteration": 200},
    },
    "CVXOPT": {
        "low": {"abstol": 1e-5, "reltol": 1e-5, "feastol": 1e-5},
        "default": {"abstol": 1e-7, "reltol": 1e-6, "feastol": 1e-7},
        "high": {"abstol": 1e-9, "reltol": 1e-8, "feastol": 1e-9},
    },
}


def preset_options(solver: str, preset: str) -> dict[str, Any]:
    """Solver options for a tolerance preset.

    Parameters
    ----------
    solver : str
        Solver name (upper case, as CVXPY spells it).
    preset : {"low", "default", "high"}

    Returns
    -------
    dict
        A fresh copy; empty for solvers without a table (their own defaults).
    """
    if preset not in ("low", "default", "high"):
        raise SolverError(f"Unknown tolerance preset {preset!r}; use 'low', 'default' or 'high'.", solver=solver)
    table = PRESETS.get(solver.upper(), {})
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in table.get(preset, {}).items()}


#: Relative objective decrease below which the re-anchoring loop stops, per solver and
#: preset: a first-order solver's objective is only accurate to about its eps.
LOOP_TOL: dict[str, dict[str, float]] = {
    "SCS": {"low": 1e-3, "default": 1e-5, "high": 1e-7},
    "SINGVAL_ADMM": {"low": 1e-4, "default": 1e-5, "high": 1e-7},
}
_DEFAULT_LOOP_TOL = {"low": 1e-4, "default": 1e-6, "high": 1e-8}


def loop_tolerance(solver: str, preset: str) -> float:
    """Default ``tol`` of :func:`singval.solve` for ``solver`` at tolerance ``preset``."""
    return LOOP_TOL.get(solver.upper(), _DEFAULT_LOOP_TOL).get(preset, _DEFAULT_LOOP_TOL["default"])


def resolve_preset(preset: str, tolerance: str | None, where: str = "singval.solve") -> str:
    """``preset``, or the value of its deprecated name ``tolerance=`` (with a ``DeprecationWarning``).

    Parameters
    ----------
    preset : {"low", "default", "high"}
    tolerance : str or None
        The old keyword's value (``None``: not given).
    where : str
        The function, for the messages.

    Raises
    ------
    SolverError
        Both given with different values.
    """
    if tolerance is None:
        return preset
    warnings.warn(f"{where}(tolerance=...) is deprecated: the solver tolerance preset is now preset=... "
                  "(same values: 'low', 'default', 'high').", DeprecationWarning, stacklevel=3)
    if preset not in ("default", tolerance):
        raise SolverError(f"{where}: got preset={preset!r} and its deprecated name tolerance={tolerance!r}; "
                          "give preset= only.")
    return tolerance
