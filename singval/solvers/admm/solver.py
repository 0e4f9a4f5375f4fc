"""A consensus ADMM for singular-value problems on simplicial maps (paper §8's "customised SDP solver").

Problem (one re-anchoring iteration; anchors ``R_j`` fixed)::

    min_x  ½ xᵀ Q x + qᵀ x  [+ c τ]
    s.t.   x_F = values (fixed entries), and for every element j, with A_j = (D x)_j:
           (A_j, t1_j) ∈ C1 = {σmax(Z) <= t}            (epigraph of σmax)
           (A_j, t2_j) ∈ C2 = {λmin(sym(R_jᵀ Z)) >= s}   (the anchored convex piece R_j·C_s)
           [Σ_j |t_j| ||A_j||² <= B]                     (energy budget, eqc)

where the scalars ``(t1, t2)`` are a linear function of a few variables ``θ`` (:mod:`.scalars`).
The splitting copies ``A = D x`` into ``Z1, Z2 (, Z3)``; the x-update is a sparse solve with the
matrix ``Q + ρ n_c DᵀWD`` that depends on neither the anchors nor ``k`` (factorised once per ρ,
:mod:`.linsolve`), the θ-update is closed form, and the z-update is the batched closed-form
projections of :mod:`.projections` (or the numba :mod:`.kernels`). The iteration itself lives in
:class:`~.loop.AdmmLoop`, shared with phase-I (:mod:`.phase1`); this module adds the main problem's
stopping rule (per-element max-norm residuals, then the SVD check of the bound), Anderson
acceleration (:mod:`.accel`) and the reported statistics.
"""

from __future__ import annotations

import logging
import time
from typing import Any, cast

import numpy as np

from singval.atoms.sigma_min import anchored_minorant
from singval.memo import remembered, singular_values
from singval.solvers.admm.accel import Anderson
from singval.solvers.admm.extract import StructuredProblem
from singval.solvers.admm.loop import AdmmLoop, Array, Residuals, Run
from singval.solvers.admm.options import INEXACT_MIN_ELEMENTS, AdmmOptions
from singval.solvers.admm.scalars import anchored_feasible, bound_violation, bsi_loop_scale

__all__ = ["AdmmOptions", "AdmmSolver"]

log = logging.getLogger("singval.admm")


class AdmmSolver(AdmmLoop):
    """State of the ADMM across re-anchoring iterations (warm starts for free)."""

    _aa: Anderson | None = None
    _m_in: float | None = None  # the working bound's margin of inexact solves (None: not started)

    # ------------------------------------------------------------- Anderson
    def _accelerator(self) -> Anderson | None:
        if self.opt.anderson <= 0 or self.kind == "eqc" or self.Z3 is not None:
            return None
        if self._aa is None or self._aa.window != self.opt.anderson:
            sw = np.sqrt(self.w)
            self._aa = Anderson(self.opt.anderson, np.concatenate([np.repeat(sw, self.d * self.d)] * 4 + [sw] * 4))
        self._aa.reset()
        self._aa.accepted = self._aa.rejected = 0
        return self._aa

    def _pack(self) -> Array:
        """The fixed-point state ``(Z1, Z2, U1, U2, T1, T2, u1, u2)`` as one vector (a copy)."""
        return np.concatenate([self.Z1.ravel(), self.Z2.ravel(), self.U1.ravel(), self.U2.ravel(),
                               self.T1, self.T2, self.u1, self.u2])

    def _unpack(self, s: Array) -> None:
        m, d = self.m, self.d
        b = m * d * d
        self.Z1, self.Z2, self.U1, self.U2 = (s[i * b:(i + 1) * b].reshape(m, d, d) for i in range(4))
        self.T1, self.T2, self.u1, self.u2 = (s[4 * b + i * m:4 * b + (i + 1) * m] for i in range(4))

    def _before_step(self, run: Run) -> None:
        """The next input: accelerated, plain, or the safeguard's fallback."""
        acc = run.acc
        if acc is None:
            return
        if run.s_in is not None:
            nxt, _ = acc.step(run.s_in, self._pack())
            self._unpack(nxt.copy())
            run.s_in = nxt
        else:
            run.s_in = self._pack()

    def _after_rebalance(self, run: Run) -> None:
        if run.acc is not None:  # the map changed with ρ: start a new history
            run.acc.reset()
            run.s_in = None

    # ------------------------------------------------------------ stopping
    def _stop_test(self, run: Run, it: int, res: Residuals) -> bool:
        """The residual test, then the SVD check of the map against the (untightened) bound.

        While the map's relative violation exceeds ``certify_tol`` the primal tolerance is divided by 4
        (at most three times) and the iteration goes on; a stop after the third with the map still over
        the bound is reported ``optimal_inaccurate`` (``run.bound_broken``), never ``optimal``. Before the
        residual test passes, an inexact solve may stop at a map that meets the bound and lowers the
        objective enough (:meth:`_offer`).
        """
        if not self._residuals_small(run, it, res):
            return self._offer(run, it)
        violation = bound_violation(self.kind, run.A, self.bound.k_value())
        if violation <= self.opt.certify_tol:
            return True
        if self._widen(run, violation):
            return False
        if run.tightened >= 3:
            run.bound_broken = True
            return True
        run.eps_rel /= 4.0
        run.tightened += 1
        return False

    def _widen(self, run: Run, violation: float) -> bool:
        """After a failed SVD check: widen the working bound's margin (kept for this solver's later solves).

        The map over the bound by ``violation`` (relative) at the residual tolerance means the margin is below
        what that tolerance leaves; it becomes ``margin + 2 violation``, at most ``margin_max`` (a 4× step
        instead left the bsi bar 0.9 % higher at the loop's cap). False when it cannot grow (at
        ``margin_max``, a flip, or eqc): then the tolerance is tightened instead.
        """
        if self.kind == "eqc" or not np.isfinite(violation) or self.margin >= self.opt.margin_max:
            return False
        self.margin = min(self.opt.margin_max, self.margin + 2.0 * violation)
        if self._m_in is not None and self._m_in < self.margin:
            self._m_in = self.margin
        # the inexact margin (now >= margin) while this solve works under it, else the margin
        working = self._m_in if run.f0 is not None and self._m_in is not None else self.margin
        self.k = self.bound.k_value() * (1.0 - working)
        log.debug("SVD check: violation %.2e, margin widened to %.2e", violation, self.margin)
        return True

    # -------------------------------------------------------------- inexact
    def __init__(self, problem: StructuredProblem, options: AdmmOptions | None = None) -> None:
        super().__init__(problem, options)
        if self._inexact_on() and self.opt.rho is None:
            self.rho *= self.opt.inexact_rho  # at scale: a stiffer, fixed ρ (see AdmmOptions.inexact_rho)
            self.adapt = 0
        # Q = c L (every energy term on the Dirichlet Hessian): the free step's solve uses the x-update's factor
        L = self.fmap.dirichlet_hessian
        c = 2.0 * sum(coeff for coeff, _ in problem.terms)
        self._q_multiple = c if problem.terms and c > 0 and all(t.H is L for _, t in problem.terms) else None
        self._free_misses = 0

    def _inexact_on(self) -> bool:
        if self.kind == "eqc" or self.n_c == 3:
            return False
        on = self.opt.inexact
        return self.m >= INEXACT_MIN_ELEMENTS if on is None else bool(on)

    def _energy(self, run: Run, x: Array) -> float:
        """The objective ``½ xᵀQx + qᵀx + c`` at ``x`` (N,) with this solve's anchors."""
        return float(0.5 * (x @ (self.Q @ x)) + run.q @ x) + run.f_const

    def _arm_inexact(self, run: Run) -> None:
        """Offers are allowed when the start map meets the bound (then it is feasible for this solve);
        the working bound is then tightened by the current inexact margin."""
        if self._m_in is None:
            self._m_in = max(self.opt.inexact_margin, self.margin)
        if self._m_in <= self.margin:
            return  # stalled before: solve exactly from now on
        if bound_violation(self.kind, run.A, self.bound.k_value()) > self.opt.certify_tol:
            return
        run.f_const = float(sum(c * t.constant() for c, t in self.p.terms))
        run.f0 = self._energy(run, run.x)
        run.next_offer = self.opt.inexact_every
        self.k = self.bound.k_value() * (1.0 - self._m_in)

    def _offer(self, run: Run, it: int) -> bool:
        """Stop at the current map if it meets the bound and lowers the objective by ``inexact_decrease``.

        A map that meets the bound without lowering the objective enough means this working bound has
        stalled: its margin is divided by 4 (:meth:`_tighten`) and the solve goes on.
        """
        if run.f0 is None or it < run.next_offer:
            return False
        run.next_offer = it + self.opt.inexact_every
        if bound_violation(self.kind, run.A, self.bound.k_value()) > self.opt.certify_tol:
            return False
        if self._energy(run, run.x) <= run.f0 - self.opt.inexact_decrease * max(1.0, abs(run.f0)):
            run.early = True
            return True
        self._tighten(run)
        return False

    def _tighten(self, run: Run) -> None:
        assert self._m_in is not None
        self._m_in /= 4.0
        if self._m_in <= self.margin:
            self._m_in = self.margin
            run.f0 = None  # an exact solve from here, under the usual margin
            if self.opt.rho is None:
                # the fixed ρ suits inexact solves; exact ones balance it (the 60k twisted bar at bcd(1.8): its
                # last 8 exact solves took 945 ADMM iterations at ρ = 40, primal 20× under its tolerance)
                self.adapt = self.opt.adapt_every
        self.k = self.bound.k_value() * (1.0 - self._m_in)

    # ------------------------------------------------------------------ solve
    def solve(self) -> dict[str, Any]:
        """Run ADMM for the current anchors / k / targets; write the variables' values; return stats."""
        t0 = time.perf_counter()
        k = self.bound.k_value()
        self.k = k if self.kind == "eqc" else k * (1.0 - self.margin)
        x, fixed_vals = self._load_start()
        q = np.zeros(self.N)
        for coeff, term in self.p.terms:
            q += coeff * term.linear()
        max_iters = self.opt.eqc_max_iters if self.kind == "eqc" else self.opt.max_iters
        run = self._new_run(x, fixed_vals, q, max_iters)
        if self._free_step(run):
            return self._finish(run, "optimal", 0, t0)
        run.acc = self._accelerator()
        if self._inexact_on():
            self._arm_inexact(run)
        status, it = self._loop(run)
        return self._finish(run, status, it, t0)

    # ------------------------------------------------------------ free step
    def _free_step(self, run: Run) -> bool:
        """Take the energy's unconstrained minimiser when it meets this solve's convex constraints.

        With ``Q = c L`` and the x-update's matrix ``M = Q + ρ n_c L = γ Q`` (``γ = (c + ρ n_c) / c``),
        ``Q_ff x_f = -q_f - Q_fc x_c`` is ``M_ff x_f = -γ q_f - M_fc x_c``: one solve with the factor the ADMM
        has. A feasible minimiser of the objective over all maps is the optimum over the feasible ones, so
        the step is exact; the ADMM restarts from it (zero duals) at the next solve.
        """
        if (not self.opt.free_step or self._q_multiple is None or self.kind not in ("bcd", "bsi", "bi")
                or self.n_c == 3 or self._free_misses >= 2):
            return False
        gamma = (self._q_multiple + self.rho * self.n_c) / self._q_multiple
        x = run.x.copy()
        x[self.free] = self.factor.solve(-gamma * run.q[self.free] - run.Mfc_x)
        A: Array = (self.D @ x).reshape(self.m, self.d, self.d)
        if not anchored_feasible(self.kind, A, run.R, self.k, self.margin):
            self._free_misses += 1
            return False
        self._free_misses = 0
        self._start(x, A)  # the ADMM's state at the minimiser (zero duals)
        if self.kind == "bsi":  # a global scale that the map meets: the geometric mean of its range
            lam = float(remembered("minorant", anchored_minorant, A, run.R).min())
            self.theta = float(np.sqrt(singular_values(A)[:, 0].max() * lam))
        run.x, run.A, run.r_pri, run.r_dual = x, A, 0.0, 0.0
        return True

    def _finish(self, run: Run, status: str, it: int, t0: float) -> dict[str, Any]:
        """Write the variables' values; the statistics of one solve."""
        x = run.x
        self.total_iterations += it
        self.x = x
        self.p.x.value = x.copy()
        bound = self.bound
        if bound.scale is not None:
            scale = float(cast(float, self.theta))
            if self.kind == "bsi" and status == "optimal" and it > 0:
                # the SVD check passed at the best scale (bound_violation); the loop judges the map with the
                # scale written here, so it gets the one it judges best rather than the ADMM's scale iterate
                sv = singular_values(run.A)
                scale = bsi_loop_scale(sv[:, 0], sv[:, -1], self.bound.k_value())
            bound.scale.value = scale
        tau = 0.0
        if bound.tau is not None:
            tau = float(cast(tuple[Array, float], self.theta)[1])
            bound.tau.value = tau
        objective = float(sum(c * (x @ (t.H @ x) + t.linear() @ x + t.constant()) for c, t in self.p.terms))
        if bound.tau is not None:
            objective += self.p.tau_in_objective * tau
        if status != "optimal" and self.kind != "eqc" and run.r_pri > 1e-2 * max(1.0, float(np.abs(run.A).max())):
            status = "infeasible_inaccurate"  # (eqc is always feasible: τ is free)
        acc = run.acc
        return {"status": status, "objective": objective, "iterations": it, "time": time.perf_counter() - t0,
                "primal_residual": run.r_pri, "dual_residual": run.r_dual, "rho": self.rho,
                "inexact": run.early, "aa_accepted": acc.accepted if acc is not None else 0,
                "aa_rejected": acc.rejected if acc is not None else 0}
