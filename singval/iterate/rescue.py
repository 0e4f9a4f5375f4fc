"""Finishing with an accurate solver: the polish step (decision 15) and stepping back (decision 16).

Which solver polishes or rescues is declared by the main backend (``Capabilities.polish_solver``,
``Capabilities.rescue_solver``); nothing here knows a backend's name.
"""

from __future__ import annotations

import logging

import numpy as np

from singval.errors import SolverError
from singval.iterate.driver import OK, Driver
from singval.iterate.first_order import set_anchors
from singval.iterate.points import Point, breaks_bounds, go_back, n_cones
from singval.iterate.result import IterationRecord
from singval.solvers.base import Capabilities, StepInfo
from singval.solvers.presets import preset_options
from singval.solvers.registry import get_backend

__all__ = ["polish_solver", "rescue_solver", "polish", "step_back", "resume"]

log = logging.getLogger("singval")


def polish_solver(polish: str | None, caps: Capabilities, preset: str) -> str | None:
    """The polish solver: ``"auto"`` means the backend's ``polish_solver`` at preset ``"high"``, else none."""
    if polish == "auto":
        return caps.polish_solver if preset == "high" else None
    return None if polish is None else str(polish).upper()


def rescue_solver(polish_name: str | None, caps: Capabilities, name: str, n_elements: int = 0) -> str | None:
    """The solver that redoes a step the loop did not accept: the polish solver, else the backend's rescue.

    The backend's ``rescue_solver`` only up to its ``rescue_max_elements`` (``n_elements``: matrices in the
    problem's largest singular-value atom); above, None (the loop resumes the step or steps back).
    """
    rescue = polish_name
    if rescue is None and (caps.rescue_max_elements is None or n_elements <= caps.rescue_max_elements):
        rescue = caps.rescue_solver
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


def resume(driver: Driver, anchors_before: list[np.ndarray], index: int) -> tuple[StepInfo, IterationRecord] | None:
    """Continue step ``index`` in the current session from where it stopped (``Session.resume``).

    The anchors go back to those the step used (``anchors_before``); the variables still hold its point.
    Returns the resumed step if it solved and its point meets the bounds (:func:`breaks_bounds`), else None
    (the caller then steps back).
    """
    set_anchors(driver.rewriter, anchors_before)
    log.info("iteration %d: resuming the step in %s", index, driver.solver_name)
    try:
        info, rec = driver.one("main", index, session_call="resume")
    except SolverError as exc:
        log.warning("resuming iteration %d failed (%s)", index, exc)
        return None
    if info.status not in OK or breaks_bounds(driver.problem, driver.rewriter) is not None:
        return None
    return info, rec
