"""The re-anchoring loop (paper Algorithms 1 and 2) with a phase-I for infeasible anchors."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Literal

import cvxpy as cp
import numpy as np

from singval.atoms.sigma_min import SigmaMin
from singval.errors import InfeasibleError, SingvalError, SolverError
from singval.iterate.result import AtomCertificate, IterationRecord, Result
from singval.lowering.rewrite import AnchorMode, Rewriter
from singval.rotations import project_to_rotations
from singval.solvers.base import Session, StepInfo
from singval.solvers.presets import loop_tolerance, preset_options
from singval.solvers.registry import default_solver, get_backend

__all__ = ["solve", "PARAMETER_MODE_MAX_ANCHORS"]

log = logging.getLogger("singval")

#: Up to this many anchor matrices ``anchor_mode="auto"`` keeps the anchors as CVXPY
#: Parameters (one compile); above it they are rebuilt as constants every iteration.
#: 0: constants always. Measured (docs/architecture.md): a Parameter-mode first compile
#: costs ~60 constant-mode compiles even with 15 anchors (0.39 s vs 0.0065 s), and DPP
#: grows quadratically with the stack; constants are never slower overall here.
PARAMETER_MODE_MAX_ANCHORS = 0

_OK = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
_INFEASIBLE = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)


def _n_cones(rewriter: Rewriter) -> int:
    return int(sum(np.prod(a.args[0].shape[:-2], dtype=int) for a in rewriter.atoms))


def _admm_supports(problem: cp.Problem) -> bool:
    from singval.solvers.admm.extract import extract

    try:
        extract(problem)
    except SolverError:
        return False
    return True


def _anchored_values(rewriter: Rewriter) -> dict[int, np.ndarray]:
    values = {}
    for anchor in rewriter.anchors:
        expr = anchor.expr
        if id(expr) not in values:
            val = expr.value
            if val is not None:
                values[id(expr)] = np.asarray(val, dtype=float)
    return values


def _reanchor(rewriter: Rewriter, values: dict[int, np.ndarray]) -> None:
    rotations: dict[int, np.ndarray] = {}
    for anchor in rewriter.anchors:
        key = id(anchor.expr)
        if key not in values:
            continue
        if key not in rotations:
            rotations[key] = project_to_rotations(values[key])
        anchor.value = rotations[key]


def _step(prev: dict[int, np.ndarray] | None, cur: dict[int, np.ndarray]) -> float | None:
    if not prev:
        return None
    steps = [np.sqrt(((cur[k] - prev[k]) ** 2).sum(axis=(-2, -1))).max() for k in cur if k in prev]
    return float(max(steps)) if steps else None


def _snapshot(problem: cp.Problem) -> dict[int, np.ndarray | None]:
    return {id(v): (None if v.value is None else np.array(v.value, copy=True)) for v in problem.variables()}


def _restore(problem: cp.Problem, snap: dict[int, np.ndarray | None]) -> None:
    for v in problem.variables():
        val = snap.get(id(v))
        if val is not None:
            v.value = val


def _certify_atoms(problem: cp.Problem, rewriter: Rewriter) -> AtomCertificate | None:
    smax, smin, flips = [], [], 0
    for atom in rewriter.atoms:
        val = atom.args[0].value
        if val is None:
            return None
        sv = np.linalg.svd(np.asarray(val, dtype=float), compute_uv=False)
        smax.append(sv[..., 0].max())
        smin.append(sv[..., -1].min())
        if isinstance(atom, SigmaMin):
            flips += int(np.sum(np.linalg.det(np.asarray(val, dtype=float)) < 0))
    violations = []
    for con in problem.constraints:
        try:
            v = con.violation()
        except (ValueError, TypeError):
            continue
        if v is not None:
            violations.append(float(np.max(v)) if np.size(v) else 0.0)
    return AtomCertificate(
        sigma_max=float(max(smax)) if smax else float("nan"),
        sigma_min=float(min(smin)) if smin else float("nan"),
        flips=flips,
        max_violation=max(violations) if violations else 0.0,
    )


class _Loop:
    """State of one :func:`solve` call."""

    def __init__(self, problem, rewriter, session, callback, max_iters, tol, step_tol):
        self.problem = problem
        self.rewriter = rewriter
        self.session: Session = session
        self.callback = callback
        self.max_iters = max_iters
        self.tol = tol
        self.step_tol = step_tol
        self.records: list[IterationRecord] = []
        self.stop_requested = False
        self.solver_name = ""
        self.prev_values: dict[int, np.ndarray] | None = _anchored_values(rewriter)

    def one(self, phase: str, index: int, first_main: bool = False) -> tuple[StepInfo, IterationRecord]:
        info = self.session.solve(phase1=(phase == "phase1"))
        if first_main and info.status in _INFEASIBLE:
            phase = "start"  # an infeasible first solve: the loop goes to phase-I
        t0 = time.perf_counter()
        step = None
        if info.status in _OK:
            values = _anchored_values(self.rewriter)
            step = _step(self.prev_values, values)
            _reanchor(self.rewriter, values)
            self.prev_values = values
        rec = IterationRecord(
            index=index, phase=phase, objective=info.objective, status=info.status, step=step,
            rewrite_time=info.rewrite_time, compile_time=info.compile_time, solve_time=info.solve_time,
            reanchor_time=time.perf_counter() - t0, solver_time=info.solver_time, setup_time=info.setup_time,
            solver_iterations=info.iterations,
        )
        self.records.append(rec)
        log.info("%s %d: %s objective %.8g (step %s, compile %.2fs, solve %.2fs)", phase, index, info.status,
                 info.objective, "-" if step is None else f"{step:.3g}", info.compile_time, info.solve_time)
        self.stop_requested = bool(self.callback(rec)) if self.callback is not None else False
        return info, rec

    def converged(self, prev_obj: float | None, obj: float, step: float | None) -> bool:
        if prev_obj is not None and abs(prev_obj - obj) <= self.tol * max(1.0, abs(obj)):
            return True
        return self.step_tol is not None and step is not None and step <= self.step_tol


#: phase-I counts as stalled when its slack fell by less than this fraction over this many iterations
#: (measured on the decimated bunny at k = 20: 0.0284 -> 0.0274 -> ... -> 0.0180 over 25 solves of a
#: region, where a larger region then took it to 0.0094 in one)
PHASE1_STALL_WINDOW = 3
PHASE1_STALL_DECREASE = 0.05


def _phase1(loop: _Loop, max_iters: int, slack_tol: float) -> float:
    """Minimise the σmin slacks with re-anchoring until they vanish; return the slack reached."""
    if not loop.rewriter.slacks and not any(isinstance(a, SigmaMin) for a in loop.rewriter.atoms):
        raise InfeasibleError("The problem is infeasible and has no sigma_min terms to relax: "
                              "check the other constraints (bounds, positions).", slack=None, solver=loop.solver_name)
    best = np.inf
    history: list[float] = []
    for it in range(max_iters):
        try:
            info, rec = loop.one("phase1", it)
        except SolverError as exc:
            if not np.isfinite(best):
                raise
            # the anchors stay those of the last phase-I iterate that solved
            raise InfeasibleError(
                f"Phase-I stopped at total slack {best:.3g} > {slack_tol:g}: {loop.solver_name} failed in phase-I "
                f"iteration {it} ({exc}).", slack=float(best), solver=loop.solver_name) from exc
        if info.status not in _OK:
            raise InfeasibleError(
                f"Phase-I failed (solver status {info.status!r}): the constraints other than sigma_min bounds "
                "cannot be met together.", slack=None if not np.isfinite(best) else best, solver=loop.solver_name)
        best = min(best, info.objective)
        if info.objective <= slack_tol:
            return info.objective
        history.append(info.objective)
        if len(history) > 1 and history[-2] - history[-1] <= loop.tol * max(1.0, abs(history[-1])):
            break
        if (len(history) > PHASE1_STALL_WINDOW
                and history[-1] > (1.0 - PHASE1_STALL_DECREASE) * history[-1 - PHASE1_STALL_WINDOW]):
            break
    raise InfeasibleError(
        f"Phase-I stopped at total slack {best:.3g} > {slack_tol:g}: no anchors found that make the "
        "sigma_min bounds feasible; loosen the bounds or start from a better map.", slack=float(best),
        solver=loop.solver_name)


#: times phase-I is resumed (towards a slack this factor times smaller) when the main problem is still
#: infeasible after it: its default target (``tol`` per slack entry, summed) can leave a few tets a little
#: outside the bound (the bunny's repair regions: slack 1.5e-3 against a target of 3.4e-3, then infeasible)
PHASE1_RESUMES = 3
PHASE1_RESUME_FACTOR = 1e-3


def _may_resume(slack: float | None, resumes: int) -> bool:
    """Whether the loop may run (``slack is None``) or resume phase-I."""
    return slack is None or (slack > 0 and resumes < PHASE1_RESUMES)


#: relative bound violation above which an ``optimal_inaccurate`` iterate is not accepted
INACCURATE_VIOLATION_RTOL = 1e-4


def _breaks_bounds(problem: cp.Problem, rewriter: Rewriter) -> float | None:
    """The constraint violation of the current point (re-anchored atoms) if it exceeds the tolerance."""
    cert = _certify_atoms(problem, rewriter)
    if cert is None:
        return None
    scale = max(1.0, cert.sigma_max) if np.isfinite(cert.sigma_max) else 1.0
    return cert.max_violation if cert.max_violation > INACCURATE_VIOLATION_RTOL * scale else None


def _fallback_point(problem: cp.Problem, rewriter: Rewriter, good: dict | None, start: dict | None) -> dict | None:
    """The last accepted iterate, or the starting point if it meets the bounds (checked re-anchored)."""
    if good is not None:
        return good
    if start is None or any(v is None for v in start.values()):
        return None
    current = _snapshot(problem)
    _restore(problem, start)
    _reanchor(rewriter, _anchored_values(rewriter))
    ok = _breaks_bounds(problem, rewriter) is None
    _restore(problem, current)
    _reanchor(rewriter, _anchored_values(rewriter))
    return start if ok else None


#: the accurate solver that finishes SINGVAL_ADMM's work (the polish step, and redoing an inaccurate step)
ADMM_POLISH_SOLVER = "CLARABEL"


def _polish_solver(polish: str | None, name: str, tolerance: str) -> str | None:
    """The polish solver: ``"auto"`` means Clarabel after SINGVAL_ADMM when ``tolerance="high"``, else none."""
    if polish == "auto":
        return ADMM_POLISH_SOLVER if name == "SINGVAL_ADMM" and tolerance == "high" else None
    return None if polish is None else str(polish).upper()


def _polish(loop: _Loop, problem: cp.Problem, rewriter: Rewriter, polish_name: str, index: int,
            good: dict, message: str) -> str:
    """One more re-anchoring iteration with an accurate solver from the final anchors (kept if it succeeds)."""
    backend = get_backend(polish_name)
    scale = rewriter.objective_scale
    rewriter.objective_scale = float(backend.objective_scale(_n_cones(rewriter)))
    loop.session = backend.session(rewriter, preset_options(backend.name, "default"), warm_start=False)
    try:
        info, _ = loop.one("polish", index)
    except SolverError as exc:
        info = None
        log.warning("polish with %s failed (%s); kept the last iterate", polish_name, exc)
    finally:
        rewriter.objective_scale = scale
    if info is not None and info.status in _OK:
        return (message + "; " if message else "") + f"polished with {polish_name}"
    _restore(problem, good)
    _reanchor(rewriter, _anchored_values(rewriter))
    return (message + "; " if message else "") + f"polish with {polish_name} failed; kept the last iterate"


def _rescue_solver(polish_name: str | None, name: str) -> str | None:
    """The solver that redoes a step the loop did not accept: the polish solver, else Clarabel after the ADMM."""
    rescue = polish_name or (ADMM_POLISH_SOLVER if name == "SINGVAL_ADMM" else None)
    return rescue if rescue != name else None


def _step_back(loop: _Loop, problem: cp.Problem, rewriter: Rewriter, point: dict, rescue: str | None, index: int,
               message: str) -> str:
    """Return to ``point`` (which meets the bounds), log why, and redo the step with ``rescue`` if given."""
    _restore(problem, point)
    _reanchor(rewriter, _anchored_values(rewriter))
    log.warning(message)
    return message if rescue is None else _polish(loop, problem, rewriter, rescue, index, point, message)


def solve(
    problem: cp.Problem,
    solver: str | None = None,
    *,
    max_iters: int = 50,
    tol: float | None = None,
    step_tol: float | None = None,
    phase1: Literal["auto", "always", "never"] = "auto",
    phase1_max_iters: int = 50,
    phase1_tol: float | None = None,
    tolerance: str = "default",
    solver_options: dict | None = None,
    anchor_mode: Literal["auto"] | AnchorMode = "auto",
    objective_scale: float | Literal["auto"] = "auto",
    warm_start: bool = False,
    polish: str | None = "auto",
    verbose: bool = False,
    callback: Callable[[IterationRecord], None] | None = None,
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
    tolerance : {"default", "low", "high"}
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
        SINGVAL_ADMM results with Clarabel when ``tolerance="high"``. Recorded with phase ``"polish"``.
        An ``optimal_inaccurate`` iterate that breaks the bounds is never accepted: the loop goes back to
        the last point that met them and (after SINGVAL_ADMM, or with ``polish`` set) redoes that step
        with the polish solver (Clarabel by default). Likewise when SINGVAL_ADMM gives up
        (``infeasible_inaccurate``) on its first solve from a start that meets the bounds.
    verbose : bool
        Solver output.
    callback : callable, optional
        Called with each :class:`IterationRecord`; returning ``True`` after a main
        iteration stops the loop (status ``"stopped"``).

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
    if not isinstance(problem, cp.Problem):
        raise SingvalError(f"singval.solve needs a cvxpy.Problem; got {type(problem).__name__}.")
    if not problem.is_dcp():
        raise SingvalError("The problem is not DCP: singval atoms need affine arguments; sigma_max may appear where "
                           "a convex term is allowed, sigma_min where a concave one is.")
    if phase1 not in ("auto", "always", "never"):
        raise SingvalError(f"phase1 must be 'auto', 'always' or 'never'; got {phase1!r}.")
    rewriter = Rewriter(problem, anchor_mode="constant")
    if anchor_mode == "auto":
        anchor_mode = "parameter" if rewriter.n_anchor_matrices <= PARAMETER_MODE_MAX_ANCHORS else "constant"
    rewriter.anchor_mode = anchor_mode
    name = (solver or default_solver(_n_cones(rewriter), admm_ok=_admm_supports(problem))).upper()
    backend = get_backend(name)
    rewriter.objective_scale = float(backend.objective_scale(_n_cones(rewriter))
                                     if objective_scale == "auto" else objective_scale)
    options = preset_options(name, tolerance)
    options.update(solver_options or {})
    if tol is None:
        tol = loop_tolerance(name, tolerance)
    if phase1_tol is None:
        n_slack = sum(int(np.prod(a.shape, dtype=int)) for a in rewriter.atoms if isinstance(a, SigmaMin))
        phase1_tol = tol * max(1, n_slack)
    session = backend.session(rewriter, options, warm_start=warm_start, verbose=verbose)
    loop = _Loop(problem, rewriter, session, callback, max_iters, tol, step_tol)
    loop.solver_name = name
    has_min = any(isinstance(a, SigmaMin) for a in rewriter.atoms)

    slack = None
    p1_point = None  # phase-I's last point: left in the variables if the main problem still fails after it
    resumes = 0

    def run_phase1() -> None:
        """Phase-I, or (after one that ran) its resumption towards a smaller slack."""
        nonlocal slack, p1_point, resumes, phase1_tol
        if slack is not None:
            resumes += 1
            phase1_tol = min(phase1_tol, slack) * PHASE1_RESUME_FACTOR
            log.info("resuming phase-I towards total slack %.3g", phase1_tol)
        slack = _phase1(loop, phase1_max_iters, phase1_tol)
        p1_point = _snapshot(problem)

    def give_up() -> None:
        """Leave phase-I's last point in the variables before an error is raised."""
        if p1_point is not None:
            _restore(problem, p1_point)

    if phase1 == "always" and has_min:
        run_phase1()

    status, message = "max_iters", ""
    prev_obj: float | None = None
    start = _snapshot(problem)
    polish_name = _polish_solver(polish, name, tolerance)
    polished = False
    good = None
    monotone = True
    index = 0
    while index < max_iters:
        try:
            info, rec = loop.one("main", index, first_main=good is None)
        except SolverError as exc:
            # A solver that fails outright on the first solve usually met an infeasible problem
            # (interior-point methods can stall instead of certifying infeasibility): repair the
            # anchors with phase-I, then retry; otherwise report the failure.
            if good is not None or phase1 == "never" or not has_min or not _may_resume(slack, resumes):
                give_up()
                raise
            log.warning("first solve failed (%s); %s phase-I", exc, "trying" if slack is None else "resuming")
            run_phase1()
            continue
        if info.status == "infeasible_inaccurate" and good is None and name == "SINGVAL_ADMM" \
                and _fallback_point(problem, rewriter, None, start) is not None:
            # the ADMM gave up (iteration cap, primal residual large) although the starting point meets the
            # bounds, so the problem is feasible: take this step with an accurate solver instead (measured:
            # the decimated bunny's f_init stage, whose repaired start has tets 10^3 smaller than the rest)
            rescue = _rescue_solver(polish_name, name)
            status, polished = "stalled", rescue is not None
            message = _step_back(loop, problem, rewriter, start, rescue, index,
                                 f"iteration {index}: {name} reported {info.status!r} from a start that meets the "
                                 "bounds; redid the step")
            break
        if info.status in _INFEASIBLE and good is None:
            if phase1 == "never" or not has_min or not _may_resume(slack, resumes):
                give_up()
                raise InfeasibleError(
                    f"The convex problem is {info.status} with the initial anchors"
                    + ("" if has_min else " (and has no sigma_min terms to relax)")
                    + ("" if slack is None else f" (after phase-I reached total slack {slack:.3g})")
                    + "; use phase1='auto' or start from a feasible map.", slack=slack, solver=name)
            if slack is not None:
                # phase-I stopped at a small positive slack that the main problem cannot absorb:
                # carry on from its anchors towards a much smaller slack
                log.info("main problem still %s after phase-I (slack %.3g): resuming phase-I", info.status, slack)
            run_phase1()
            continue  # retry the main problem from the repaired anchors
        if info.status not in _OK:
            if good is None:
                raise SolverError(f"{name} returned status {info.status!r} on the first solve.",
                                  solver=name, status=info.status)
            _restore(problem, good)
            values = _anchored_values(rewriter)
            _reanchor(rewriter, values)
            status = "stalled"
            message = f"iteration {index}: {name} returned {info.status!r}; kept the last good iterate"
            log.warning(message)
            break
        if info.status == "optimal_inaccurate":
            violation = _breaks_bounds(problem, rewriter)
            fallback = _fallback_point(problem, rewriter, good, start) if violation is not None else None
            if fallback is not None:
                # an inaccurate solve (e.g. a first-order method at its iteration limit) that breaks the
                # bounds is not an improvement: go back to the last point that met them and, after
                # SINGVAL_ADMM, take that step once more with an accurate solver
                rescue = _rescue_solver(polish_name, name)
                status, polished = "stalled", rescue is not None
                message = _step_back(loop, problem, rewriter, fallback, rescue, index,
                                     f"iteration {index}: {name} returned an inaccurate point violating the bounds "
                                     f"by {violation:.3g}; kept the last iterate that met them")
                break
        good = _snapshot(problem)
        if prev_obj is not None and info.objective > prev_obj + 10 * tol * max(1.0, abs(prev_obj)):
            monotone = False
            log.warning("objective increased from %.10g to %.10g at iteration %d (solver inaccuracy?)",
                        prev_obj, info.objective, index)
        if loop.converged(prev_obj, info.objective, rec.step):
            status = "converged"
            break
        if loop.stop_requested:
            status = "stopped"
            message = f"the callback asked to stop after iteration {index}"
            break
        if not rewriter.anchors:
            status = "converged"
            message = "no anchors: one convex solve"
            break
        prev_obj = info.objective
        index += 1

    if polish_name is not None and not polished and good is not None and status in ("converged", "max_iters",
                                                                                      "stopped"):
        message = _polish(loop, problem, rewriter, polish_name, index + 1, good, message)

    objective = problem.objective.value
    objective = float(objective) if objective is not None else float("nan")
    problem._status = cp.OPTIMAL if status == "converged" else cp.OPTIMAL_INACCURATE
    problem._value = objective
    return Result(
        status=status,
        solver=name,
        solver_version=backend.version(),
        objective=objective,
        iterations=loop.records,
        anchors={a.name(): np.array(a.value, copy=True) for a in rewriter.anchors},
        certificate=_certify_atoms(problem, rewriter),
        phase1_slack=slack,
        monotone=monotone,
        total_time=time.perf_counter() - t_start,
        message=message,
    )
