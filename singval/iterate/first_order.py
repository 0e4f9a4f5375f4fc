"""First-order conic solvers in the loop: check each step's map by SVD, redo a failing step tighter.

A first-order method meets its constraints only to about its ``eps``. A backend that says so with
:meth:`~singval.solvers.base.Backend.bound_margin` > 0 solves with every LMI tightened by that margin; the
loop checks the map of each step against the real bounds (:data:`FIRST_ORDER_ACCEPT_RTOL`) before accepting
it and, when it misses them, redoes the step once from the same anchors with a :data:`TIGHTER_EPS_FACTOR`-times
smaller ``eps`` (same margin). A step that still misses falls to the loop's usual rule (back to the last point
that met the bounds); with no such point the map is kept and its certificate fails loudly (``bound_violated``).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

__all__ = ["FIRST_ORDER_ACCEPT_RTOL", "TIGHTER_EPS_FACTOR", "FirstOrderGuard", "anchor_values", "redo_tighter",
           "set_anchors", "sigma_bound_violation", "tighter_options"]

log = logging.getLogger("singval")

#: A first-order step is accepted when its bound violation, relative to each element's σmax, is at most this:
#: the app certificates allow 1e-4 relative; SINGVAL_ADMM checks its maps at 2e-5 likewise.
FIRST_ORDER_ACCEPT_RTOL = 2e-5
#: The redo of a step that missed the bounds runs at ``eps / TIGHTER_EPS_FACTOR`` (and 4x the iteration cap).
TIGHTER_EPS_FACTOR = 100.0


def tighter_options(options: dict[str, Any]) -> dict[str, Any]:
    """``options`` with ``eps_abs``/``eps_rel`` divided by :data:`TIGHTER_EPS_FACTOR` (floor 1e-9)."""
    out = dict(options)
    for key in ("eps_abs", "eps_rel"):
        out[key] = max(1e-9, float(options.get(key, 1e-4)) / TIGHTER_EPS_FACTOR)
    out["max_iters"] = 4 * int(options.get("max_iters", 100_000))
    return out


def sigma_bound_violation(problem: Any, rewriter: Any, rtol: float = FIRST_ORDER_ACCEPT_RTOL) -> float | None:
    """Worst relative violation of the constraints that hold a singular-value atom (the bounds), if over ``rtol``.

    Judged per element like the certificate (:func:`~singval.iterate.points.breaks_bounds` with ``bounds_only``:
    each entry of a bound on a stack against that element's σmax, so crushed elements count; it was the worst
    absolute violation against ``rtol · max(1, σmax)`` over all elements). Other constraints (a handle's equality,
    which SCS meets to ~1e-4) are not bounds: a step is not redone for them (measured: bar_l1cm, which has no
    bound, redid every SCS step at eps/100, 45,675 SCS iterations for one).
    """
    from singval.iterate.points import breaks_bounds

    return breaks_bounds(problem, rewriter, rtol, bounds_only=True)


def anchor_values(rewriter: Any) -> list[np.ndarray]:
    """Copies of the anchors' current values (to redo a step from them)."""
    return [np.array(a.value, copy=True) for a in rewriter.anchors]


def set_anchors(rewriter: Any, values: list[np.ndarray]) -> None:
    """Give the anchors back the values :func:`anchor_values` took (a step redone or resumed from them)."""
    for a, v in zip(rewriter.anchors, values, strict=True):
        a.value = v


def redo_tighter(driver: Any, backend: Any, options: dict[str, Any], anchors_before: list[np.ndarray], index: int,
                 violation: float) -> Any | None:
    """Redo step ``index`` from ``anchors_before`` at a tighter eps; its StepInfo if its map meets the bounds.

    Parameters
    ----------
    driver : singval.iterate.driver.Driver
    backend : Backend
        The run's backend (its :meth:`~singval.solvers.base.Backend.bound_margin` is > 0).
    options : dict
        The run's solver options (the margin stays the one they imply).
    anchors_before : list of ndarray
        :func:`anchor_values` before the step.
    index : int
    violation : float
        How far the step's map missed (for the log).

    Returns
    -------
    StepInfo or None
        None when the redo fails or misses the bounds too (the loop then steps back).
    """
    from singval.errors import SolverError
    from singval.iterate.driver import OK

    rewriter = driver.rewriter
    set_anchors(rewriter, anchors_before)
    log.info("iteration %d: %s's map missed the bounds by %.3g (relative); redoing the step at eps/%g", index,
             backend.name, violation, TIGHTER_EPS_FACTOR)
    saved = driver.session
    driver.session = backend.session(rewriter, tighter_options(options), warm_start=False,
                                     margin=backend.bound_margin(options))
    try:
        info, _ = driver.one("main", index)
    except SolverError as exc:
        log.warning("the tighter re-solve of iteration %d failed (%s)", index, exc)
        return None
    finally:
        driver.session = saved
    if info.status not in OK:
        return None
    left = sigma_bound_violation(driver.problem, rewriter)
    if left is not None:
        log.warning("iteration %d: the tighter re-solve still misses the bounds by %.3g (relative)", index, left)
        return None
    return info


class FirstOrderGuard:
    """The main phase's check of a first-order backend's steps (used when ``backend.bound_margin(options) > 0``).

    Parameters
    ----------
    backend : Backend
    options : dict
        The run's solver options.
    """

    def __init__(self, backend: Any, options: dict[str, Any]) -> None:
        self.backend = backend
        self.options = dict(options)
        self.before: list[np.ndarray] = []

    def remember(self, rewriter: Any) -> None:
        """Keep the anchors a step starts from (a redo starts from them too)."""
        self.before = anchor_values(rewriter)

    def check(self, driver: Any, index: int, info: Any) -> tuple[Any, bool]:
        """``(info, missed)``: the step (or its tighter redo) and whether its map still misses the bounds."""
        violation = sigma_bound_violation(driver.problem, driver.rewriter)
        if violation is None:
            return info, False
        redone = redo_tighter(driver, self.backend, self.options, self.before, index, violation)
        return (info, True) if redone is None else (redone, False)
