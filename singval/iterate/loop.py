"""The re-anchoring loop (paper Algorithms 1 and 2): set-up, then its phases, then the result.

The phases are separate objects with the rules each owns: :class:`~singval.iterate.phase1.Phase1`
(repairing infeasible anchors), :class:`~singval.iterate.main.MainPhase` (re-anchored solves, accepting
or rejecting each iterate), :mod:`~singval.iterate.rescue` (step back / polish with an accurate solver).
What a backend can do (phase-I, polish, rescue) comes from its declared
:class:`~singval.solvers.base.Capabilities`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import cvxpy as cp
import numpy as np

from singval.atoms.sigma_min import SigmaMin
from singval.errors import SingvalError
from singval.iterate.driver import Callback, Driver
from singval.iterate.first_order import FirstOrderGuard
from singval.iterate.main import MainPhase
from singval.iterate.phase1 import Phase1, Phase1Mode
from singval.iterate.points import certify_atoms, n_cones, n_elements
from singval.iterate.rescue import polish as polish_step
from singval.iterate.rescue import polish_solver, rescue_solver
from singval.iterate.result import Result
from singval.lowering.rewrite import AnchorMode, Rewriter
from singval.progressbar import ProgressBar
from singval.solvers.base import Backend, Session
from singval.solvers.presets import loop_tolerance, preset_options, resolve_preset
from singval.solvers.registry import default_solver_for, get_backend

__all__ = ["solve", "PARAMETER_MODE_MAX_ANCHORS"]

#: Up to this many anchor matrices ``anchor_mode="auto"`` keeps the anchors as CVXPY
#: Parameters (one compile); above it they are rebuilt as constants every iteration.
#: 0: constants always. Measured (docs/architecture.md): a Parameter-mode first compile
#: costs ~60 constant-mode compiles even with 15 anchors (0.39 s vs 0.0065 s), and DPP
#: grows quadratically with the stack; constants are never slower overall here.
PARAMETER_MODE_MAX_ANCHORS = 0


def solve(
    problem: cp.Problem,
    solver: str | None = None,
    *,
    max_iters: int = 50,
    tol: float | None = None,
    step_tol: float | None = None,
    phase1: Phase1Mode = "auto",
    phase1_max_iters: int = 50,
    phase1_tol: float | None = None,
    preset: str = "default",
    solver_options: dict[str, Any] | None = None,
    anchor_mode: Literal["auto"] | AnchorMode = "auto",
    objective_scale: float | Literal["auto"] = "auto",
    warm_start: bool = False,
    polish: str | None = "auto",
    rescue: bool = True,
    verbose: bool = False,
    callback: Callback | None = None,
    progress: bool | None = None,
    tolerance: str | None = None,
) -> Result:
    """Solve a problem with singular-value atoms by re-anchoring (paper Algorithm 2).

    Each iteration solves the convex problem with every ``sigma_min`` anchored at
    its current rotation, then sets each :class:`~singval.Anchor` to the polar
    rotation of its expression's new value. The objective never increases.

    Parameters
    ----------
    problem : cvxpy.Problem
        DCP problem that may contain ``sigma_max`` / ``sigma_min`` atoms and Anchors.
    solver : str, optional
        A usable backend (``singval.solvers.usable_solvers()``); by default
        Clarabel for small problems, SCS for large ones.
    max_iters : int
        Most main-phase solves.
    tol : float, optional
        Stop when the objective decreases by at most ``tol * max(1, |f|)``; by default
        matched to the solver's accuracy (:func:`singval.solvers.presets.loop_tolerance`).
    step_tol : float, optional
        Also stop when ``max_j ||A_j^(n) - A_j^(n-1)||_F <= step_tol`` (Algorithm 2's test).
    phase1 : {"auto", "always", "never"}
        ``"auto"``: run phase-I when the first solve is infeasible.
    phase1_max_iters : int
        Most phase-I solves.
    phase1_tol : float, optional
        Phase-I succeeds when the slacks' sum is at most ``phase1_tol``
        (default: ``tol`` times the number of slack entries).
    preset : {"default", "low", "high"}
        Solver tolerance preset (:mod:`singval.solvers.presets`).
    solver_options : dict, optional
        Extra solver options (override the preset).
    anchor_mode : {"auto", "constant", "parameter"}
        How anchors enter each solve; ``"auto"`` picks Parameters (one compile)
        up to :data:`PARAMETER_MODE_MAX_ANCHORS` anchor matrices (currently none),
        constants otherwise.
    objective_scale : float or "auto"
        Factor on the objective inside the solver (values reported unscaled);
        ``"auto"`` lets the backend choose (SCS: the number of singular-value matrices).
    warm_start : bool
        Warm-start SCS from the previous iterate's (x, y, s). Off by default: measured on the bcd bars,
        re-anchoring changes the LMIs enough that the old duals are a worse start than zero (594 tets:
        one iteration took 3,050 SCS iterations warm vs 550 cold; 2,016 tets: 1,825 either way over 4
        iterations, ``benchmarks/results/levers.md``). SINGVAL_ADMM keeps its own state regardless.
    polish : str or None
        After the loop, one more iteration with this solver (``"CLARABEL"``, ``"SCS"``...) at its
        default preset from the final anchors, for an accurate last point; ``"auto"`` (default) polishes
        with the backend's declared ``capabilities.polish_solver`` when ``preset="high"`` (SINGVAL_ADMM:
        Clarabel). Recorded with phase ``"polish"``.
        An ``optimal_inaccurate`` iterate that breaks the bounds is never accepted: the loop goes back to
        the last point that met them and redoes that step with the polish solver, else the backend's
        ``capabilities.rescue_solver`` (SINGVAL_ADMM: Clarabel). Likewise when a backend that declares
        ``gives_up_infeasible`` reports ``infeasible_inaccurate`` on its first solve from a start that meets
        the bounds. Phase-I is solved by the main session, or by a session of the backend it names
        (``Session.phase1_solver()``; SINGVAL_ADMM: Clarabel for eqc problems).
    rescue : bool
        Redo a rejected step (the polish or rescue solver, or a resume in the backend; see ``polish``). False: just
        go back to the last point that met the bounds, for a caller that only needs a feasible point (the
        parameterisation's local repair: measured on bunny-40k, Clarabel redid five regional steps of
        2.5k–6k tets in 105 s of a 120 s phase-I).
    verbose : bool
        Solver output.
    callback : callable, optional
        Called with each :class:`IterationRecord`; returning ``True`` after a main
        iteration stops the loop (status ``"stopped"``).
    progress : bool, optional
        A ``tqdm`` bar advanced once per solve (objective and status beside it). Default: shown in a
        Jupyter kernel (or with ``SINGVAL_PROGRESS=1``), not on a terminal (:mod:`singval.progressbar`).
    tolerance : str, optional
        Deprecated name of ``preset`` (a ``DeprecationWarning``); ``tol`` is the loop's stopping tolerance.
    Returns
    -------
    Result
        The variables of ``problem`` hold the final point; ``problem.value`` and
        ``problem.status`` are set too.

    Raises
    ------
    InfeasibleError
        The first anchors are infeasible and phase-I cannot repair them (or ``phase1="never"``). When
        the main problem fails after a phase-I that ran, the variables hold phase-I's last point (a caller
        that only needs feasibility can certify it).
    SolverError
        Unknown/unusable solver or solver failure on the first solve.
    """
    t_start = time.perf_counter()
    preset = resolve_preset(preset, tolerance)
    _check_arguments(problem, phase1)
    setup = _set_up(problem, solver, anchor_mode, objective_scale, preset, solver_options, tol)
    tol = setup.tol
    if phase1_tol is None:
        n_slack = sum(int(np.prod(a.shape, dtype=int)) for a in setup.rewriter.atoms if isinstance(a, SigmaMin))
        phase1_tol = tol * max(1, n_slack)
    session = setup.backend.session(setup.rewriter, setup.options, warm_start=warm_start, verbose=verbose)
    with ProgressBar(max_iters, f"singval {setup.name}", progress=progress, unit="solve") as bar:
        driver = Driver(problem, setup.rewriter, session, callback, tol, step_tol, setup.name, bar)
        p1 = Phase1(driver, phase1, phase1_max_iters, phase1_tol, _phase1_sessions(driver, setup, verbose))
        if phase1 == "always" and p1.has_min:
            p1.run()

        caps = setup.backend.capabilities
        polish_name = polish_solver(polish, caps, preset)
        guard = (FirstOrderGuard(setup.backend, setup.options) if setup.backend.bound_margin(setup.options) > 0
                 else None)
        redo = rescue_solver(polish_name, caps, setup.name, n_elements(setup.rewriter)) if rescue else None
        main = MainPhase(driver, p1, max_iters, redo, caps.gives_up_infeasible, guard,
                         resumes=caps.resumes and rescue, first_order=caps.first_order)
        main.run()
        if polish_name is not None and not main.polished and main.good is not None \
                and main.status in ("converged", "max_iters", "stopped"):
            main.message = polish_step(driver, polish_name, main.index + 1, main.good, main.message)
    return _finish(driver, setup, main, p1, time.perf_counter() - t_start)


@dataclass
class _SetUp:
    """What :func:`solve` derives from its arguments before the first solve."""

    rewriter: Rewriter
    name: str
    backend: Backend
    options: dict[str, Any]
    tol: float


def _check_arguments(problem: cp.Problem, phase1: str) -> None:
    if not isinstance(problem, cp.Problem):
        raise SingvalError(f"singval.solve needs a cvxpy.Problem; got {type(problem).__name__}.")
    if not problem.is_dcp():
        raise SingvalError("The problem is not DCP: singval atoms need affine arguments; sigma_max may appear where "
                           "a convex term is allowed, sigma_min where a concave one is.")
    if phase1 not in ("auto", "always", "never"):
        raise SingvalError(f"phase1 must be 'auto', 'always' or 'never'; got {phase1!r}.")


def _set_up(problem: cp.Problem, solver: str | None, anchor_mode: str, objective_scale: float | str,
            preset: str, solver_options: dict[str, Any] | None, tol: float | None) -> _SetUp:
    """Rewriter (anchor mode, objective scale), backend, solver options and loop tolerance."""
    rewriter = Rewriter(problem, anchor_mode="constant")
    if anchor_mode == "auto":
        anchor_mode = "parameter" if rewriter.n_anchor_matrices <= PARAMETER_MODE_MAX_ANCHORS else "constant"
    rewriter.anchor_mode = anchor_mode  # type: ignore[assignment]
    name = (solver or default_solver_for(problem, n_cones(rewriter))).upper()
    backend = get_backend(name)
    rewriter.objective_scale = float(backend.objective_scale(n_cones(rewriter))
                                     if objective_scale == "auto" else objective_scale)
    options = preset_options(name, preset)
    options.update(solver_options or {})
    return _SetUp(rewriter, name, backend, options, loop_tolerance(name, preset) if tol is None else tol)


def _phase1_sessions(driver: Driver, setup: _SetUp, verbose: bool) -> Callable[[], Session]:
    """The factory of phase-I's session: the main one, or the one the main session names (default preset)."""

    def make() -> Session:
        delegate = driver.session.phase1_solver()
        if delegate is None:
            return driver.session
        other = get_backend(delegate)
        return other.session(setup.rewriter, preset_options(other.name, "default"), warm_start=True, verbose=verbose)

    return make


def _finish(driver: Driver, setup: _SetUp, main: MainPhase, p1: Phase1, elapsed: float) -> Result:
    """The result; ``problem.value`` and ``problem.status`` set as CVXPY would."""
    problem, rewriter = driver.problem, setup.rewriter
    value = problem.objective.value
    objective = float(value) if value is not None else float("nan")
    problem._status = cp.OPTIMAL if main.status == "converged" else cp.OPTIMAL_INACCURATE
    problem._value = objective  # type: ignore[assignment]  # private hook (tests/test_cvxpy_hooks.py)
    return Result(
        status=main.status,
        solver=setup.name,
        solver_version=setup.backend.version(),
        objective=objective,
        iterations=driver.records,
        anchors={a.name(): np.array(a.value, copy=True) for a in rewriter.anchors},
        certificate=certify_atoms(problem, rewriter),
        phase1_slack=p1.slack,
        monotone=main.monotone,
        total_time=elapsed,
        message=main.message,
    )
