"""A consensus ADMM for singular-value problems on simplicial maps (paper §8's "customised SDP solver").

Problem (one re-anchoring iteration; anchors ``R_j`` fixed)::

    min_x  ½ xᵀ Q x + qᵀ x  [+ c τ]
    s.t.   x_F = values (fixed entries), and for every element j, with A_j = (D x)_j:
           (A_j, t1_j) ∈ C1 = {σmax(Z) <= t}            (epigraph of σmax)
           (A_j, t2_j) ∈ C2 = {λmin(sym(R_jᵀ Z)) >= s}   (the anchored convex piece R_j·C_s)
           [Σ_j |t_j| ||A_j||² <= B]                     (energy budget, eqc)

where the scalars ``(t1, t2)`` are a linear function of a few variables ``θ``
(bcd: ``t1 = t, t2 = t/k`` per element; bi: constants ``k, 1/k``; bsi: ``t1 = k s,
t2 = s/k`` with one global ``s``; eqc: ``t1 = k t2 + τ``). The splitting copies
``A = D x`` into ``Z1, Z2 (, Z3)``; the x-update is a sparse solve with the matrix
``Q + ρ n_c DᵀWD`` that depends on neither the anchors nor ``k`` (factorised once per
ρ, per coordinate when the energy is isotropic), the θ-update is closed form, and
the z-update is the batched closed-form projections of :mod:`.projections`.
Stopping uses per-element (max-norm) residuals, so no single element can hide a
violation behind a global average (DESIGN.md's warning).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from singval.errors import SolverError
from singval.solvers.admm import kernels
from singval.solvers.admm.accel import Anderson
from singval.solvers.admm.extract import StructuredProblem
from singval.solvers.admm.linsolve import FreeSolve
from singval.solvers.admm.projections import project_anchored_min, project_ball, project_sigma_max_epigraph

__all__ = ["AdmmOptions", "AdmmSolver"]

log = logging.getLogger("singval.admm")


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


class AdmmSolver:
    """State of the ADMM across re-anchoring iterations (warm starts for free)."""

    def __init__(self, problem: StructuredProblem, options: AdmmOptions | None = None) -> None:
        self.p = problem
        self.opt = options or AdmmOptions()
        bound = problem.bound
        fmap = bound.fmap
        self.fmap = fmap
        self.kind = bound.kind
        self.m, self.d = fmap.m, fmap.d
        self.N = fmap.x.size
        self.D = fmap.D
        self.w = fmap.volumes
        self.w9 = fmap.volume_weights
        self.L = fmap.dirichlet_hessian
        Q = sp.csr_matrix((self.N, self.N))
        for coeff, term in problem.terms:
            Q = Q + 2.0 * coeff * term.H
        self.Q = Q.tocsr()
        self.n_c = 2 + (1 if problem.budgets else 0)
        for q, _ in problem.budgets:
            if q.H is not fmap.dirichlet_hessian:
                raise SolverError("SINGVAL_ADMM supports energy budgets on the Dirichlet energy only.",
                                  solver="SINGVAL_ADMM")
        cols, self._fixed_parts = self._fixed_layout()
        self.fixed_cols = cols
        self.free = np.setdiff1d(np.arange(self.N), cols)
        trQ = float(self.Q.diagonal().sum())
        trL = float(self.L.diagonal().sum())
        if self.opt.rho is not None:
            self.rho = float(self.opt.rho)
        elif self.kind == "eqc":
            # eqc's objective is the scalar τ: nothing sets a curvature scale, and residual
            # balancing drives ρ to oscillation (measured); a fixed ρ = 100 matches Clarabel's k.
            self.rho = 100.0
        else:
            self.rho = 10.0 * trQ / trL if trQ > 0 else 1.0
        self.adapt = self.opt.adapt_every if self.kind != "eqc" else 0
        self._factor_rho = None
        self.x: np.ndarray | None = None
        self.total_iterations = 0

    # ------------------------------------------------------------------ setup
    def _fixed_layout(self):
        if not self.p.fixed:
            return np.zeros(0, dtype=np.int64), []
        cols = np.concatenate([f.cols for f in self.p.fixed])
        if np.unique(cols).size != cols.size:
            raise SolverError("SINGVAL_ADMM: an entry of x is fixed twice; merge the positional constraints.",
                              solver="SINGVAL_ADMM")
        return cols, self.p.fixed

    def _fixed_values(self) -> np.ndarray:
        if not self._fixed_parts:
            return np.zeros(0)
        return np.concatenate([np.asarray(f.values(), dtype=float).ravel() for f in self._fixed_parts])

    def _factorize(self) -> None:
        M = (self.Q + self.rho * self.n_c * self.L).tocsr()
        self.M = M
        self.factor = FreeSolve(M, self.free, self.d, self.opt.linsolve)
        self._factor_rho = self.rho

    def _scalars(self, theta):
        """``(t1, t2)`` from θ."""
        k = self.k
        if self.kind == "bcd":
            return theta, theta / k
        if self.kind == "bi":
            return np.full(self.m, k), np.full(self.m, (1.0 + self.opt.margin) ** 2 / k)
        if self.kind == "bsi":
            return np.full(self.m, k * theta), np.full(self.m, theta / k)
        t2, tau = theta
        return k * t2 + tau, t2

    def _theta_update(self, v1: np.ndarray, v2: np.ndarray):
        k, w, rho = self.k, self.w, self.rho
        if self.kind == "bcd":
            return (v1 + v2 / k) / (1.0 + 1.0 / k**2)
        if self.kind == "bi":
            return None
        if self.kind == "bsi":
            return max(float(np.sum(w * (k * v1 + v2 / k)) / np.sum(w * (k**2 + 1.0 / k**2))), 0.0)
        c = self.p.tau_in_objective
        tau = float(np.sum(w * (v1 - k * v2)) / np.sum(w) - c * (k**2 + 1) / (rho * np.sum(w)))
        t2 = (k * (v1 - tau) + v2) / (k**2 + 1)
        return (t2, tau)

    def _start(self, x: np.ndarray) -> None:
        """(Re)start from map ``x``: copies and scalars from its differentials, zero duals."""
        self.x = x.copy()
        A = (self.D @ x).reshape(self.m, self.d, self.d)
        self.Z1, self.Z2 = A.copy(), A.copy()
        self.Z3 = A.copy() if self.n_c == 3 else None
        self.U1, self.U2 = np.zeros_like(A), np.zeros_like(A)
        self.U3 = np.zeros_like(A) if self.n_c == 3 else None
        s = np.linalg.svd(A, compute_uv=False)
        k = self.k
        if self.kind == "bcd":
            self.theta = s[:, 0].copy()
        elif self.kind == "bi":
            self.theta = None
        elif self.kind == "bsi":
            self.theta = float(np.sqrt(max(s[:, 0].max() * max(s[:, -1].min(), 1e-12), 1e-12)))
        else:
            t2 = s[:, -1].copy()
            self.theta = (t2, float(np.max(s[:, 0] - k * t2)))
        self.T1, self.T2 = (np.array(v, dtype=float) for v in self._scalars(self.theta))
        self.u1, self.u2 = np.zeros(self.m), np.zeros(self.m)

    def _dual_residual(self, x, q, dZ, Usum) -> tuple[float, float]:
        free = self.free
        if not free.size:
            return 0.0, 1.0
        s_vec = self.rho * (self.D.T @ (self.w9 * dZ.ravel()))[free]
        y_vec = self.rho * (self.D.T @ (self.w9 * Usum.ravel()))[free]
        scale = max(float(np.abs((self.Q @ x)[free]).max()), float(np.abs(q[free]).max()),
                    float(np.abs(y_vec).max()), 1e-300)
        return float(np.abs(s_vec).max()), scale

    def _bound_violation(self, A: np.ndarray) -> float:
        """Largest relative violation of the user's (untightened) bound by the differentials ``A``."""
        k = self.p.bound.k_value()
        if self.kind == "eqc":
            return 0.0
        s = np.linalg.svd(A, compute_uv=False)
        if np.any(np.linalg.det(A) <= 0):
            return np.inf
        if self.kind == "bcd":
            return float(np.max(s[:, 0] / s[:, -1]) / k - 1.0)
        if self.kind == "bi":
            return float(max(s[:, 0].max() / k - 1.0, 1.0 - s[:, -1].min() * k))
        # bsi is certified with the best global scale s* = sqrt(max σmax · min σmin) (as the apps do)
        return float(np.sqrt(s[:, 0].max() / max(s[:, -1].min(), 1e-300)) / k - 1.0)

    # ------------------------------------------------------------- Anderson
    def _accelerator(self) -> Anderson | None:
        if self.opt.anderson <= 0 or self.kind == "eqc" or self.Z3 is not None:
            return None
        if getattr(self, "_aa", None) is None or self._aa.window != self.opt.anderson:
            sw = np.sqrt(self.w)
            self._aa = Anderson(self.opt.anderson, np.concatenate([np.repeat(sw, self.d * self.d)] * 4 + [sw] * 4))
        self._aa.reset()
        self._aa.accepted = self._aa.rejected = 0
        return self._aa

    def _pack(self) -> np.ndarray:
        """The fixed-point state ``(Z1, Z2, U1, U2, T1, T2, u1, u2)`` as one vector (a copy)."""
        return np.concatenate([self.Z1.ravel(), self.Z2.ravel(), self.U1.ravel(), self.U2.ravel(),
                               self.T1, self.T2, self.u1, self.u2])

    def _unpack(self, s: np.ndarray) -> None:
        m, d = self.m, self.d
        b = m * d * d
        self.Z1, self.Z2, self.U1, self.U2 = (s[i * b:(i + 1) * b].reshape(m, d, d) for i in range(4))
        self.T1, self.T2, self.u1, self.u2 = (s[4 * b + i * m:4 * b + (i + 1) * m] for i in range(4))

    # ------------------------------------------------------------------ solve
    def solve(self) -> dict:
        """Run ADMM for the current anchors / k / targets; write the variables' values; return stats."""
        t0 = time.perf_counter()
        k = self.p.bound.k_value()
        self.k = k if self.kind == "eqc" else k * (1.0 - self.opt.margin)
        xv = self.p.x.value
        if xv is None:
            xv = self.fmap.V.ravel()
        if self.x is None or not np.array_equal(np.asarray(xv, dtype=float), self.x):
            self._start(np.asarray(xv, dtype=float))
        if self._factor_rho != self.rho:
            self._factorize()
        R = np.asarray(self.fmap.anchor.value, dtype=float)
        opt = self.opt
        q = np.zeros(self.N)
        for coeff, term in self.p.terms:
            q += coeff * term.linear()
        fixed_vals = self._fixed_values()
        x = self.x
        x[self.fixed_cols] = fixed_vals
        free = self.free
        Mfc_x = self.M[free][:, self.fixed_cols] @ fixed_vals if self.fixed_cols.size else 0.0
        budget = self.p.budgets[0][1] if self.p.budgets else None
        fixed_bounds = self.kind == "bi"
        m, d = self.m, self.d
        alpha = opt.alpha
        it = 0
        eps_rel = opt.eps_rel
        tightened = 0
        tau_prev = np.inf
        status = "optimal_inaccurate"
        r_pri = r_dual = np.inf
        max_iters = opt.eqc_max_iters if self.kind == "eqc" else opt.max_iters
        use_kernels = kernels.AVAILABLE and d == 3 and opt.numba
        acc = self._accelerator()
        s_in = None
        for it in range(1, max_iters + 1):
            if acc is not None:  # the next input: accelerated, plain, or the safeguard's fallback
                if s_in is not None:
                    nxt, _ = acc.step(s_in, self._pack())
                    self._unpack(nxt.copy())
                    s_in = nxt
                else:
                    s_in = self._pack()
            # x-update
            V = (self.Z1 - self.U1) + (self.Z2 - self.U2)
            if self.Z3 is not None:
                V = V + (self.Z3 - self.U3)
            rhs = -q + self.rho * (self.D.T @ (self.w9 * V.ravel()))
            x[free] = self.factor.solve(rhs[free] - Mfc_x)
            A = (self.D @ x).reshape(m, d, d)
            # θ-update
            if not fixed_bounds:
                self.theta = self._theta_update(self.T1 - self.u1, self.T2 - self.u2)
            t1, t2 = self._scalars(self.theta)
            # over-relaxed points
            A1 = alpha * A + (1 - alpha) * self.Z1
            A2 = alpha * A + (1 - alpha) * self.Z2
            s1 = alpha * t1 + (1 - alpha) * self.T1
            s2 = alpha * t2 + (1 - alpha) * self.T2
            Z1_old, Z2_old = self.Z1, self.Z2
            # z-update (projections)
            if use_kernels:
                self.Z1, self.T1 = kernels.project_sigma_max_epigraph3(A1 + self.U1, s1 + self.u1, fixed_bounds)
                self.Z2, self.T2 = kernels.project_anchored_min3(A2 + self.U2, s2 + self.u2, R, fixed_bounds)
            else:
                self.Z1, self.T1 = project_sigma_max_epigraph(A1 + self.U1, s1 + self.u1, fixed_t=fixed_bounds)
                self.Z2, self.T2 = project_anchored_min(A2 + self.U2, s2 + self.u2, R, fixed_s=fixed_bounds)
            if fixed_bounds:
                self.T1, self.T2 = t1.copy(), t2.copy()
            # dual update
            self.U1 += A1 - self.Z1
            self.U2 += A2 - self.Z2
            self.u1 += s1 - self.T1
            self.u2 += s2 - self.T2
            if self.Z3 is not None:
                A3 = alpha * A + (1 - alpha) * self.Z3
                Z3_old = self.Z3
                self.Z3 = project_ball(A3 + self.U3, self.w, budget)
                self.U3 += A3 - self.Z3
            if it % opt.check_every and it < max_iters:
                continue
            dZ = (self.Z1 - Z1_old) + (self.Z2 - Z2_old)
            Usum = self.U1 + self.U2
            res = np.maximum(np.sqrt(np.sum((A - self.Z1) ** 2, axis=(1, 2))),
                             np.sqrt(np.sum((A - self.Z2) ** 2, axis=(1, 2))))
            res = np.maximum(res, np.maximum(np.abs(t1 - self.T1), np.abs(t2 - self.T2)))
            if self.Z3 is not None:
                res = np.maximum(res, np.sqrt(np.sum((A - self.Z3) ** 2, axis=(1, 2))))
                dZ = dZ + (self.Z3 - Z3_old)
                Usum = Usum + self.U3
            # primal: per element (what the certificate sees); dual: the stationarity residual
            # ρ Dᵀ W Σ_c ΔZ_c on the free entries, relative to the terms it balances.
            scale = max(1.0, float(np.sqrt(np.max(np.sum(A * A, axis=(1, 2))))))
            r_pri = float(res.max())
            r_dual, dual_scale = self._dual_residual(x, q, dZ, Usum)
            if self.kind == "eqc":
                # the objective is τ alone: test its change between checks instead of the
                # x-space stationarity, whose scale (the constraint forces) is tiny here
                tau_now = float(self.theta[1])
                dual_ok = abs(tau_now - tau_prev) <= opt.eps_dual * max(1.0, abs(tau_now)) * 0.1
                tau_prev = tau_now
            else:
                dual_ok = r_dual <= opt.eps_dual * dual_scale
            log.debug("it %d rho %.3g r_pri %.3e (tol %.3e) r_dual %.3e (tol %.3e)", it, self.rho, r_pri,
                      opt.eps_abs + eps_rel * scale, r_dual, opt.eps_dual * dual_scale)
            if it >= opt.min_iters and r_pri <= opt.eps_abs + eps_rel * scale and dual_ok:
                violation = self._bound_violation(A)
                if violation <= opt.certify_tol or tightened >= 3:
                    status = "optimal"
                    break
                eps_rel /= 4.0  # the bound is not met to certify_tol yet: iterate further
                tightened += 1
            if self.adapt and it % self.adapt == 0:
                rel_p = r_pri / scale
                rel_d = r_dual / dual_scale
                factor = 0.0
                if rel_p > opt.adapt_ratio * rel_d:
                    factor = 2.0
                elif rel_d > opt.adapt_ratio * rel_p:
                    factor = 0.5
                if factor:
                    self.rho *= factor
                    for U in (self.U1, self.U2, self.U3):
                        if U is not None:
                            U /= factor
                    self.u1 /= factor
                    self.u2 /= factor
                    self._factorize()
                    if acc is not None:  # the map changed with ρ: start a new history
                        acc.reset()
                        s_in = None
                    Mfc_x = self.M[free][:, self.fixed_cols] @ fixed_vals if self.fixed_cols.size else 0.0
        self.total_iterations += it
        self.x = x
        self.p.x.value = x.copy()
        bound = self.p.bound
        if bound.scale is not None:
            bound.scale.value = float(self.theta)
        if bound.tau is not None:
            bound.tau.value = float(self.theta[1])
        objective = float(sum(c * (x @ (t.H @ x) + t.linear() @ x + t.constant()) for c, t in self.p.terms))
        if bound.tau is not None:
            objective += self.p.tau_in_objective * float(self.theta[1])
        if status != "optimal" and self.kind != "eqc" and r_pri > 1e-2 * max(1.0, float(np.abs(A).max())):
            status = "infeasible_inaccurate"  # (eqc is always feasible: τ is free)
        return {"status": status, "objective": objective, "iterations": it, "time": time.perf_counter() - t0,
                "primal_residual": r_pri, "dual_residual": r_dual, "rho": self.rho,
                "aa_accepted": acc.accepted if acc is not None else 0,
                "aa_rejected": acc.rejected if acc is not None else 0}
