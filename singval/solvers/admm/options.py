"""Settings of the SINGVAL_ADMM iteration (:class:`AdmmOptions`), one source of truth for every option."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AdmmOptions"]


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
    min_iters, check_every : int
        Iterations before the first stopping test, and between tests.
    certify_tol : float
        Before stopping, the map ``A = D x`` itself is checked against the (untightened)
        bound by SVD; while its relative violation exceeds this, the primal tolerance is
        divided by 4 (at most three times) and the iteration goes on.
    numba : bool
        Use the numba kernels (:mod:`.kernels`) for 3×3 projections when numba is installed.
    linsolve : str
        Factorisation of the x-update matrix (:mod:`.linsolve`): ``"auto"`` (the fastest
        installed), ``"cholespy"`` or ``"superlu"``.
    anderson : int
        Window of the safeguarded Anderson acceleration (:mod:`.accel`; 0: plain ADMM, the default). Used
        for bi/bsi/bcd without energy budgets. Off by default: with window 10 an ADMM solve of the arap +
        bcd(1.3) bar from rest anchors (tests/solvers/test_admm.py) reported ``infeasible_inaccurate`` at
        loop iteration 1, so the loop stalled at objective 0.0339 where the plain ADMM reaches 0.02967.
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
    min_iters: int = 5
    check_every: int = 5
    certify_tol: float = 2e-5
    eqc_max_iters: int = 400
    numba: bool = True
    linsolve: str = "auto"
    anderson: int = 0
