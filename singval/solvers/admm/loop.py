"""The ADMM iteration shared by the main solver (:mod:`.solver`) and phase-I (:mod:`.phase1`).

One iteration: the x-update (a solve with the factorised ``Q + ρ n_c DᵀWD`` on the free entries), the
θ-update (:mod:`.scalars`), over-relaxation, the z-update (per-element projections), the scaled dual
update. Every ``check_every`` iterations the per-element (max-norm) primal residual and the x-space
stationarity residual are measured (:meth:`AdmmLoop._residuals`); the subclasses decide when to stop
(:meth:`AdmmLoop._stop_test`) and what to report. The state (copies ``Z``, duals ``U``, scalars, ``ρ``)
lives on the object, so the next re-anchoring iteration starts warm.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from singval import interrupts
from singval.errors import SolverError
from singval.memo import singular_values
from singval.solvers.admm import fused, kernels
from singval.solvers.admm.accel import Anderson
from singval.solvers.admm.extract import StructuredProblem
from singval.solvers.admm.linsolve import FreeSolve
from singval.solvers.admm.options import AdmmOptions
from singval.solvers.admm.projections import project_anchored_min, project_ball, project_sigma_max_epigraph
from singval.solvers.admm.scalars import Theta, initial_theta, scalars, theta_update
from singval.structure import FixedEntries, SingularValueBound

__all__ = ["AdmmLoop", "Array", "Residuals", "Run", "weighted_transpose"]

Array = NDArray[np.float64]

log = logging.getLogger("singval.admm")


@dataclass
class Run:
    """The per-solve state of the loop (the persistent state is on :class:`AdmmLoop`).

    ``A`` (m, d, d), ``t1``/``t2`` (m,) and the ``*_old`` copies are those of the latest iteration.
    """

    x: Array
    q: Array
    fixed_vals: Array
    Mfc_x: Array | float
    R: Array
    budget: float | None
    fixed_bounds: bool
    use_kernels: bool
    max_iters: int
    eps_rel: float
    A: Array
    t1: Array | None = None
    t2: Array | None = None
    Z1_old: Array | None = None
    Z2_old: Array | None = None
    Z3_old: Array | None = None
    tightened: int = 0
    bound_broken: bool = False  # stopped after the last tightening with the map still over the bound
    tau_prev: float = np.inf
    r_pri: float = np.inf
    r_dual: float = np.inf
    acc: Anderson | None = None
    s_in: Array | None = None
    f0: float | None = None
    f_const: float = 0.0
    next_offer: int = 0
    early: bool = False


class Residuals(NamedTuple):
    """Primal residual (max over elements) and its scale; dual residual (max norm) and its scale."""

    r_pri: float
    scale: float
    r_dual: float
    dual_scale: float


def weighted_transpose(D: sp.csr_matrix, w9: Array) -> sp.csr_matrix:
    """``Dᵀ W`` as its own CSR matrix (``W = diag(w9)``, the weights of the 9 entries of each element).

    scipy's product with ``D.T`` (a CSC view of the CSR ``D``) scatters into the output; this one gathers
    row by row and needs no weighting pass (60k tets: 2.3 -> 1.6 ms per product, measured).

    Parameters
    ----------
    D : sparse matrix, shape (9m, 3n)
    w9 : ndarray, shape (9m,)

    Returns
    -------
    scipy.sparse.csr_matrix, shape (3n, 9m)
    """
    return sp.csr_matrix(D.T @ sp.diags(w9))


class AdmmLoop:
    """The ADMM's persistent state and its iteration for a :class:`~.extract.StructuredProblem`."""

    #: the z- and dual updates may go through :mod:`.fused` (option ``fused``; phase-I, whose σmin copy has
    #: its own z-update, cannot)
    fuses_updates = True

    def __init__(self, problem: StructuredProblem, options: AdmmOptions | None = None) -> None:
        self.p = problem
        self.opt = options or AdmmOptions()
        if problem.bound is None:
            raise SolverError("SINGVAL_ADMM needs a bi/bsi/bcd/eqc bound.", solver="SINGVAL_ADMM")
        self.bound: SingularValueBound = problem.bound
        fmap = self.bound.fmap
        self.fmap = fmap
        self.kind = self.bound.kind
        self.m, self.d = fmap.m, fmap.d
        self.N = fmap.x.size
        self.D = fmap.D
        self.w: Array = fmap.volumes
        self.ball_w: Array = self.w  # the weights of the budget's norm
        self.w9: Array = fmap.volume_weights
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
        self.rho = self._initial_rho()
        self.adapt = self.opt.adapt_every if self.kind != "eqc" else 0
        self._factor_rho: float | None = None
        self.x: Array | None = None
        self.theta: Theta = None
        self.k = self.bound.k_value()
        self.margin = self.opt.margin  # the working bound's relative margin (the main solver may widen it)
        self.total_iterations = 0

    # ------------------------------------------------------------------ setup
    @cached_property
    def DtW(self) -> sp.csr_matrix:
        """``Dᵀ W`` (:func:`weighted_transpose`) for the weights ``w9``, built at first use (phase-I sets its
        own weights in its constructor, before any)."""
        return weighted_transpose(self.D, self.w9)

    def _initial_rho(self) -> float:
        if self.opt.rho is not None:
            return float(self.opt.rho)
        if self.kind == "eqc":
            # eqc's objective is the scalar τ: nothing sets a curvature scale, and residual
            # balancing drives ρ to oscillation (measured); a fixed ρ = 100 matches Clarabel's k.
            return 100.0
        trQ = float(self.Q.diagonal().sum())
        trL = float(self.L.diagonal().sum())
        return 10.0 * trQ / trL if trQ > 0 else 1.0

    def _fixed_layout(self) -> tuple[NDArray[np.int64], list[FixedEntries]]:
        if not self.p.fixed:
            return np.zeros(0, dtype=np.int64), []
        cols = np.concatenate([f.cols for f in self.p.fixed])
        if np.unique(cols).size != cols.size:
            raise SolverError("SINGVAL_ADMM: an entry of x is fixed twice; merge the positional constraints.",
                              solver="SINGVAL_ADMM")
        return cols, self.p.fixed

    def _fixed_values(self) -> Array:
        if not self._fixed_parts:
            return np.zeros(0)
        return np.concatenate([np.asarray(f.values(), dtype=float).ravel() for f in self._fixed_parts])

    def _pinned_values(self, x: Array) -> Array:
        """Values of the fixed entries ``fixed_cols`` this solve."""
        return self._fixed_values()

    def _system(self) -> sp.csr_matrix:
        """The x-update's matrix ``Q + ρ n_c L``."""
        return (self.Q + self.rho * self.n_c * self.L).tocsr()

    def _factorize(self) -> None:
        self.M = self._system()
        self.factor = FreeSolve(self.M, self.free, self.d, self.opt.linsolve)
        self._factor_rho = self.rho

    def _fixed_rhs(self, fixed_vals: Array) -> Array | float:
        """``M_fc x_c``: the fixed entries' share of the x-update's right-hand side."""
        return self.M[self.free][:, self.fixed_cols] @ fixed_vals if self.fixed_cols.size else 0.0

    def _start(self, x: Array, A: Array | None = None) -> None:
        """(Re)start from map ``x``: copies and scalars from its differentials ``A`` (computed when not given),
        zero duals."""
        self.x = x.copy()
        if A is None:
            A = (self.D @ x).reshape(self.m, self.d, self.d)
        self.Z1: Array = A.copy()
        self.Z2: Array = A.copy()
        self.Z3: Array | None = A.copy() if self.n_c == 3 else None
        self.U1: Array = np.zeros_like(A)
        self.U2: Array = np.zeros_like(A)
        self.U3: Array | None = np.zeros_like(A) if self.n_c == 3 else None
        s = cast(Array, singular_values(A))
        self.theta = initial_theta(self.kind, s, self.k)
        self.T1, self.T2 = (np.array(v, dtype=float) for v in self._scalars(self.theta))
        self.u1: Array = np.zeros(self.m)
        self.u2: Array = np.zeros(self.m)

    def _load_start(self) -> tuple[Array, Array]:
        """The map to start from (the variable's value, else the rest shape) with its fixed entries set."""
        xv = self.p.x.value
        xv = np.asarray(self.fmap.V.ravel() if xv is None else xv, dtype=float)
        if self.x is None or not np.array_equal(xv, self.x):
            self._start(xv)
        assert self.x is not None
        x = self.x
        fixed_vals = self._pinned_values(x)
        x[self.fixed_cols] = fixed_vals
        return x, fixed_vals

    def _new_run(self, x: Array, fixed_vals: Array, q: Array, max_iters: int) -> Run:
        """The per-solve state; factorises first if ρ changed."""
        if self._factor_rho != self.rho:
            self._factorize()
        return Run(x=x, q=q, fixed_vals=fixed_vals, Mfc_x=self._fixed_rhs(fixed_vals),
                   R=np.asarray(self.fmap.anchor.value, dtype=float),
                   budget=self.p.budgets[0][1] if self.p.budgets else None, fixed_bounds=self.kind == "bi",
                   use_kernels=kernels.AVAILABLE and self.d == 3 and self.opt.numba, max_iters=max_iters,
                   eps_rel=self.opt.eps_rel, A=(self.D @ x).reshape(self.m, self.d, self.d))

    def _scalars(self, theta: Theta) -> tuple[Array, Array]:
        return scalars(self.kind, theta, self.k, self.m, self.margin)

    # -------------------------------------------------------------- iterate
    def _loop(self, run: Run) -> tuple[str, int]:
        """Iterate until :meth:`_check` says stop or ``run.max_iters``; (status, iterations)."""
        it = 0
        for it in range(1, run.max_iters + 1):
            self._before_step(run)
            self._step(run)
            if it % self.opt.check_every and it < run.max_iters:
                continue
            interrupts.checkpoint()  # every check_every iterations: a stop request lost in a finaliser
            if self._check(run, it):
                return ("optimal_inaccurate" if run.bound_broken else "optimal"), it
        return "optimal_inaccurate", it

    def _before_step(self, run: Run) -> None:
        """Hook before each iteration (the main solver's Anderson acceleration)."""

    def _project(self, run: Run, Y1: Array, s1: Array, Y2: Array, s2: Array) -> tuple[Array, Array, Array, Array]:
        """The z-update of the σmax and σmin copies: ``(Z1, T1, Z2, T2)``."""
        Z1, T1 = self._project_sigma_max(run, Y1, s1)
        if run.use_kernels:
            Z2, T2 = kernels.project_anchored_min3(Y2, s2, run.R, run.fixed_bounds)
        else:
            Z2, T2 = project_anchored_min(Y2, s2, run.R, fixed_s=run.fixed_bounds)
        return Z1, T1, Z2, T2

    def _project_sigma_max(self, run: Run, Y: Array, t: Array) -> tuple[Array, Array]:
        if run.use_kernels:
            return kernels.project_sigma_max_epigraph3(Y, t, run.fixed_bounds)
        return project_sigma_max_epigraph(Y, t, fixed_t=run.fixed_bounds)

    def _step(self, run: Run) -> None:
        """One ADMM iteration (x, θ, z and dual updates) on the persistent state."""
        m, d, alpha = self.m, self.d, self.opt.alpha
        x = run.x
        V = (self.Z1 - self.U1) + (self.Z2 - self.U2)
        if self.Z3 is not None:
            assert self.U3 is not None
            V = V + (self.Z3 - self.U3)
        rhs = -run.q + self.rho * (self.DtW @ V.ravel())
        x[self.free] = self.factor.solve(rhs[self.free] - run.Mfc_x)
        A: Array = (self.D @ x).reshape(m, d, d)
        if not run.fixed_bounds:
            self.theta = theta_update(self.kind, self.T1 - self.u1, self.T2 - self.u2, self.k, self.w, self.rho,
                                      self.p.tau_in_objective)
        t1, t2 = self._scalars(self.theta)
        run.Z1_old, run.Z2_old, run.Z3_old = self.Z1, self.Z2, self.Z3
        run.A, run.t1, run.t2 = A, t1, t2
        if run.use_kernels and self.fuses_updates and self.opt.fused:
            # the numpy lines below in one pass, with the same bits
            self.Z1, self.T1, self.Z2, self.T2 = fused.relax_project_dual3(
                A, alpha, run.fixed_bounds, run.R, self.Z1, self.U1, self.T1, self.u1, t1, self.Z2, self.U2,
                self.T2, self.u2, t2)
            self._budget_step(run, A, alpha)
            return
        # over-relaxed points
        A1 = alpha * A + (1 - alpha) * self.Z1
        A2 = alpha * A + (1 - alpha) * self.Z2
        s1 = alpha * t1 + (1 - alpha) * self.T1
        s2 = alpha * t2 + (1 - alpha) * self.T2
        self.Z1, self.T1, self.Z2, self.T2 = self._project(run, A1 + self.U1, s1 + self.u1, A2 + self.U2, s2 + self.u2)
        if run.fixed_bounds:
            self.T1, self.T2 = t1.copy(), t2.copy()
        self.U1 += A1 - self.Z1
        self.U2 += A2 - self.Z2
        self.u1 += s1 - self.T1
        self.u2 += s2 - self.T2
        self._budget_step(run, A, alpha)

    def _budget_step(self, run: Run, A: Array, alpha: float) -> None:
        """The energy budget's copy (eqc's ball around the start), when there is one: its z- and dual update."""
        if self.Z3 is not None:
            assert self.U3 is not None and run.budget is not None
            A3 = alpha * A + (1 - alpha) * self.Z3
            self.Z3 = project_ball(A3 + self.U3, self.ball_w, run.budget)
            self.U3 += A3 - self.Z3

    # ------------------------------------------------------------ residuals
    def _residuals(self, run: Run) -> Residuals:
        """Primal: per element (what the certificate sees); dual: the stationarity residual
        ``ρ Dᵀ W Σ_c ΔZ_c`` on the free entries, relative to the terms it balances."""
        A = run.A
        assert run.Z1_old is not None and run.Z2_old is not None and run.t1 is not None and run.t2 is not None
        dZ = (self.Z1 - run.Z1_old) + (self.Z2 - run.Z2_old)
        Usum = self.U1 + self.U2
        res = np.maximum(np.sqrt(np.sum((A - self.Z1) ** 2, axis=(1, 2))),
                         np.sqrt(np.sum((A - self.Z2) ** 2, axis=(1, 2))))
        res = np.maximum(res, np.maximum(np.abs(run.t1 - self.T1), np.abs(run.t2 - self.T2)))
        if self.Z3 is not None:
            assert self.U3 is not None and run.Z3_old is not None
            res = np.maximum(res, np.sqrt(np.sum((A - self.Z3) ** 2, axis=(1, 2))))
            dZ = dZ + (self.Z3 - run.Z3_old)
            Usum = Usum + self.U3
        scale = max(1.0, float(np.sqrt(np.max(np.sum(A * A, axis=(1, 2))))))
        run.r_pri = float(res.max())
        run.r_dual, dual_scale = self._dual_residual(run.x, run.q, dZ, Usum)
        return Residuals(run.r_pri, scale, run.r_dual, dual_scale)

    def _dual_residual(self, x: Array, q: Array, dZ: Array, Usum: Array) -> tuple[float, float]:
        free = self.free
        if not free.size:
            return 0.0, 1.0
        both = self.DtW @ np.column_stack([dZ.ravel(), Usum.ravel()])  # one pass over Dᵀ W for the two
        s_vec = self.rho * both[free, 0]
        y_vec = self.rho * both[free, 1]
        scale = max(float(np.abs((self.Q @ x)[free]).max()), float(np.abs(q[free]).max()),
                    float(np.abs(y_vec).max()), 1e-300)
        return float(np.abs(s_vec).max()), scale

    def _dual_ok(self, run: Run, res: Residuals) -> bool:
        if self.kind != "eqc":
            return res.r_dual <= self.opt.eps_dual * res.dual_scale
        # the objective is τ alone: test its change between checks instead of the x-space
        # stationarity, whose scale (the constraint forces) is tiny here
        assert isinstance(self.theta, tuple)
        tau_now = float(self.theta[1])
        ok = abs(tau_now - run.tau_prev) <= self.opt.eps_dual * max(1.0, abs(tau_now)) * 0.1
        run.tau_prev = tau_now
        return ok

    def _residuals_small(self, run: Run, it: int, res: Residuals) -> bool:
        """Both residual tests pass (after ``min_iters``)."""
        dual_ok = self._dual_ok(run, res)
        opt = self.opt
        log.debug("it %d rho %.3g r_pri %.3e (tol %.3e) r_dual %.3e (tol %.3e)", it, self.rho, res.r_pri,
                  opt.eps_abs + run.eps_rel * res.scale, res.r_dual, opt.eps_dual * res.dual_scale)
        return it >= opt.min_iters and res.r_pri <= opt.eps_abs + run.eps_rel * res.scale and dual_ok

    def _stop_test(self, run: Run, it: int, res: Residuals) -> bool:
        """Whether to stop, given this check's residuals (the main solver adds the SVD check)."""
        return self._residuals_small(run, it, res)

    def _check(self, run: Run, it: int) -> bool:
        """A residual check: stop, or go on (balancing ρ every ``adapt`` iterations)."""
        res = self._residuals(run)
        if self._stop_test(run, it, res):
            return True
        if self.adapt and it % self.adapt == 0:
            self._rebalance(run, res.r_pri / res.scale, res.r_dual / res.dual_scale)
        return False

    def _rebalance(self, run: Run, rel_p: float, rel_d: float) -> None:
        """Residual balancing: ρ doubled or halved (scaled duals rescaled, the factor rebuilt)."""
        factor = 0.0
        if rel_p > self.opt.adapt_ratio * rel_d:
            factor = 2.0
        elif rel_d > self.opt.adapt_ratio * rel_p:
            factor = 0.5
        if not factor:
            return
        self.rho *= factor
        for U in (self.U1, self.U2, self.U3):
            if U is not None:
                U /= factor
        self.u1 /= factor
        self.u2 /= factor
        self._factorize()
        self._after_rebalance(run)
        run.Mfc_x = self._fixed_rhs(run.fixed_vals)

    def _after_rebalance(self, run: Run) -> None:
        """Hook after a change of ρ."""
