"""Finishing with an accurate solver: the polish step (decision 15) and stepping back (decision 16).

Which solver polishes or rescues is declared by the main backend (``Capabilities.polish_solver``,
``Capabilities.rescue_solver``); nothing here knows a backend's name.
"""

from __future__ import annotations

import logging

from singval.errors import SolverError
from singval.iterate.driver import OK, Driver
from singval.iterate.points import Point, go_back, n_cones
from singval.solvers.base import Capabilities, StepInfo
from singval.solvers.presets import preset_options
from singval.solvers.registry import get_backend

__all__ = ["polish_solver", "rescue_solver", "polish", "step_back"]

log = logging.getLogger("singval")


def polish_solver(polish: str | None, caps: Capabilities, preset: str) -> str | None:
    """The polish solver: ``"auto"`` means the backend's ``polish_solver`` at preset ``"high"``, else none."""
    if polish == "auto":
        return caps.polish_solver if preset == "high" else None
    return None if polish is None else str(polish).upper()


def rescue_solver(polish_name: str | None, caps: Capabilities, name: str) -> str | None:
    """The solver that redoes a step the loop did not accept: the polish solver, else the backend's rescue."""
    rescue = polish_name or caps.rescue_solver
    return rescue if rescue != name else None


def _join(message: str, more: str) -> str:
    return (message + "; " if message else "") + more


def polish(driver: Driver, name: str, index: int, good: Point, message: str) -> str:
    """One more re-anchoring iteration with solver ``name`` (default preset) from the current anchors.

    Kept if it solves; otherwise the variables go back to ``good``. Returns ``message`` with the outcome.
    """
    backend = get_backend(name)
    rewriter = driver.rewriter
    scale = rewriter.objective_scale
    rewriter.objective_scale = float(backend.objective_scale(n_cones(rewriter)))
    driver.session = backend.session(rewriter, preset_options(backend.name, "default"), warm_start=False)
    info: StepInfo | None
    try:
        info, _ = driver.one("polish", index)
    except SolverError as exc:
        info = None
        log.warning("polish with %s failed (%s); kept the last iterate", name, exc)
    finally:
        rewriter.objective_scale = scale
    if info is not None and info.status in OK:
        return _join(message, f"polished with {name}")
    go_back(driver.problem, rewriter, good)
    return _join(message, f"polish with {name} failed; kept the last iterate")


def step_back(driver: Driver, point: Point, rescue: str | None, index: int, message: str) -> str:
    """Return to ``point`` (which meets the bounds), log why, and redo the step with ``rescue`` if given."""
    go_back(driver.problem, driver.rewriter, point)
    log.warning(message)
    return message if rescue is None else polish(driver, rescue, index, point, message)
