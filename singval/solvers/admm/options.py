"""Settings of the SINGVAL_ADMM iteration (:class:`AdmmOptions`), one source of truth for every option."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AdmmOptions", "INEXACT_MIN_ELEMENTS"]

#: from this many elements SINGVAL_ADMM solves inexactly inside the loop by default (``inexact=None``)
INEXACT_MIN_ELEMENTS = 20_000


@dataclass
class AdmmOptions:
    """Settings of :class:`AdmmSolver`.

    Attributes
    ----------
    eps_abs, eps_rel : float
        Primal test: the per-element residual ``max_j max_c ||A_j - Z_cj||`` is at most
        ``eps_abs + eps_rel * max_j ||A_j||`` (this is what the certificate sees).
    eps_dual : float
        Dual test: the stationarity residual ``ρ Dᵀ W Σ_c ΔZ_c`` (free entries, max norm) is at
        most ``eps_dual`` times the largest of ``Qx``, ``q`` and ``ρ Dᵀ W Σ_c U_c``.
    max_iters : int
        ADMM iterations per convex solve.
    rho : float or None
        Initial penalty; None: 10 × the energy's curvature relative to ``DᵀWD``.
    alpha : float
        Over-relaxation (1.6 measured best on the Figure 2 bar).
    adapt_every : int
        Residual balancing every this many iterations (0: fixed ρ).
    margin : float
        Relative tightening of bi/bsi/bcd bounds inside the ADMM (``k(1 - margin)``), so that
        the residual left at the stopping tolerance still certifies the bound itself.
    margin_max : float
        Widest margin (0, the default: the margin never widens). With ``margin_max > margin``, when the
        map fails the SVD check below at the residual tolerance the margin first widens (by twice the
        relative violation, at most to this; kept for the solver's later solves), which costs far fewer
        iterations than tightening the tolerance but leaves the map inside the bound by up to this:
        bsi-ICP's bone pair 11,110 → 4,365 ADMM iterations at 4e-3 (the ICP app's default, its bound
        being a schedule), where the bar configs ended 0.2–0.4 % above Clarabel's objective (measured).
    min_iters, check_every : int
        Iterations before the first stopping test, and between tests.
    certify_tol : float
        Before stopping, the map ``A = D x`` itself is checked against the (untightened)
        bound by SVD; while its relative violation exceeds this, the margin widens (up to
        ``margin_max``), then the primal tolerance is divided by 4 (at most three times), and
        the iteration goes on.
    numba : bool
        Use the numba kernels (:mod:`.kernels`) for 3×3 projections when numba is installed.
    fused : bool
        With the numba kernels: over-relaxation, projections and dual updates of the σmax and σmin copies in
        one pass (:mod:`.fused`; the same iterates to the last bit as the numpy lines, which ``False`` keeps
        for comparison); an energy budget's third copy (eqc) is updated after it. Not for phase-I.
    free_step : bool
        Before iterating, try the energy's unconstrained minimiser (one solve with the x-update's factor,
        when the energy's Hessian is a multiple of the Dirichlet one, as for ARAP and Dirichlet): when it
        meets this solve's convex constraints with its anchors (:func:`.scalars.anchored_feasible`) it is
        this solve's exact optimum, taken with 0 ADMM iterations. bi/bsi/bcd without energy budgets; after
        two misses in a row it is not tried again by this solver (the bound binds).
    linsolve : str
        Factorisation of the x-update matrix (:mod:`.linsolve`): ``"auto"`` (the fastest
        installed), ``"cholespy"`` or ``"superlu"``.
    anderson : int
        Window of the safeguarded Anderson acceleration (:mod:`.accel`; 0: plain ADMM, the default). Used
        for bi/bsi/bcd without energy budgets. Off by default: with window 10 an ADMM solve of the arap +
        bcd(1.3) bar from rest anchors (tests/solvers/test_admm.py) reported ``infeasible_inaccurate`` at
        loop iteration 1, so the loop stalled at objective 0.0339 where the plain ADMM reaches 0.02967.
    inexact : bool or None
        Inexact solves inside the re-anchoring loop (None, the default: on from
        :data:`INEXACT_MIN_ELEMENTS` elements; bi/bsi/bcd without energy budgets). Every
        ``inexact_every`` iterations the current map ``x`` is offered as the solve's result before
        the stopping test passes; it is taken only if (a) the solve started from a map that meets
        the bound, (b) the objective at ``x`` is below the start's by at least ``inexact_decrease``
        times ``max(1, |f_start|)``, and (c) the map itself meets the (untightened) bound by SVD
        to ``certify_tol`` with no flipped element, the same test the exact stop applies. (b)
        keeps the loop's objective strictly decreasing and, as it is above the loop's tolerance (1.1× in the presets),
        never lets the loop stop on an inexact step: once the decrease stalls every solve runs to
        the full stopping test, as without this option.
    inexact_every : int
        Iterations between offers (each costs a mat-vec, and an SVD of every element when (b) holds).
    inexact_margin : float
        While inexact, the working bound is ``k(1 - inexact_margin)`` instead of ``k(1 - margin)``, so
        that the map meets the real bound long before the ADMM's residuals are small (measured on the
        bend: the map's violation falls ~1.6× per 25 iterations, the objective settles far sooner). When
        a map meets the bound but the objective has not fallen by ``inexact_decrease``, the margin is
        divided by 4 (kept for later solves); once at ``margin`` every solve is exact.
    inexact_rho : float
        With ``inexact`` on and ``rho`` None, the initial ρ is multiplied by this and held fixed
        (no residual balancing). Measured on the bcd(2) bend at 8k tets to the loop's tolerance:
        369 ADMM iterations per solve with the balanced ρ (20, drifting to 5), 191 with ρ fixed
        at 40, 80 was worse than 40; the map's bound violation, the slowest quantity, falls faster.
        Once the inexact margin has stalled (every later solve exact), residual balancing is back on:
        the 60k twisted bar at bcd(1.8) then took 570 instead of 945 ADMM iterations in its last 8
        solves, dual-limited at ρ = 40 with the primal residual 20× under its tolerance (measured).
    inexact_decrease : float
        Least decrease of an inexact step, relative to ``max(1, |objective|)`` like the loop's
        ``tol``; keep it above that ``tol`` (the presets: 1.1×), so the loop never stops on an inexact step.
    eqc_max_iters : int
        Iterations per solve for eqc. An eqc step needs no exact ``τ``: the caller certifies
        each map's distortion by SVD and lowers ``k`` to it; the ADMM state carries over to the
        next call, so capped solves interleave re-anchoring with ADMM progress.
    """

    eps_abs: float = 1e-6
    eps_rel: float = 1e-4
    eps_dual: float = 1e-4
    max_iters: int = 5000
    rho: float | None = None
    alpha: float = 1.6
    adapt_every: int = 50
    adapt_ratio: float = 10.0
    margin: float = 5e-5
    margin_max: float = 0.0
    min_iters: int = 5
    check_every: int = 5
    certify_tol: float = 2e-5
    eqc_max_iters: int = 400
    inexact: bool | None = None
    inexact_every: int = 25
    inexact_margin: float = 1e-3
    inexact_rho: float = 2.0
    inexact_decrease: float = 1.1e-5
    numba: bool = True
    fused: bool = True
    free_step: bool = True
    linsolve: str = "auto"
    anderson: int = 0
