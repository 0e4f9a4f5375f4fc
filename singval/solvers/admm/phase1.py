"""Phase-I inside SINGVAL_ADMM: minimise the total σmin slack with the ADMM's own splitting.

Problem (one re-anchoring iteration; anchors ``R_j`` fixed)::

    min_{x, θ, ξ}  Σ_j ξ_j
    s.t.  x_F = values, σmax(A_j) <= t1_j(θ), λmin(sym(R_jᵀ A_j)) >= t2_j(θ) - ξ_j, ξ_j >= 0
          [Σ_j |t_j| ||A_j||² <= B]

— the problem :class:`singval.iterate.rewrite.Rewriter` builds for a conic solver with ``phase1=True``.
The splitting is the main ADMM's (:mod:`.solver`): ``A = D x`` copied into ``Z1`` (σmax epigraph),
``Z2`` (anchored σmin piece) and, with a budget, ``Z3``; the slack ``ξ_j`` belongs to the ``Z2`` block
only, so its z-update is the proximal map of ``c_j ξ_j`` (``c_j = 1 / (ρ w_j)``, the volume-weighted
norm) over ``{(Z, T, ξ) : λmin(sym(Rᵀ Z)) >= T - ξ, ξ >= 0}``, in closed form
(:func:`prox_slack_min`). With no energy the x-update is a solve with ``ρ n_c DᵀWD``.

The reported objective is the slack of the map itself, ``Σ_j max(0, t2_j* - λmin(sym(R_jᵀ A_j)))``
with the best scalars for ``A`` (bcd: ``t2 = σmax/k``), at the main ADMM's working bound, so "zero"
means the next main solve starts feasible. Inside, the bound is tightened by ``margin`` more, and the
solve stops as soon as the map's own slack is zero.
"""

from __future__ import annotations

import time
from typing import Any, cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from singval.solvers.admm import phase1_kernels
from singval.solvers.admm.extract import StructuredProblem
from singval.solvers.admm.loop import AdmmLoop, Run
from singval.solvers.admm.options import AdmmOptions
from singval.solvers.admm.projections import _hypograph_of_min, anchored_rebuild, anchored_split

Array = NDArray[np.float64]

__all__ = ["AdmmPhase1", "PHASE1_MARGIN", "map_slack", "prox_slack_min"]

#: relative tightening of the bound inside phase-I (on top of the main ADMM's margin): the map's own
#: slack is zero once the ADMM's primal residual is below this fraction of the bound
PHASE1_MARGIN = 1e-3

#: phase-I's fixed penalty: the price of a unit of slack in the prox is 1/ρ. Measured on the first repair
#: region of the decimated bunny (3,917 tets, k = 400; Clarabel's optimum 0.026): the map's slack after 1,500
#: iterations was 4.1 (ρ = 100), 1.3 (10), 0.34 (1), 0.100 (0.1), 0.096 (0.01 and 0.001: every deficit
#: goes to slack at once, the prox no longer depends on ρ)
PHASE1_RHO = 0.1

#: iterations between checks of the map's own slack (an SVD and an eigvalsh of every element: checked at
#: every residual test they were 30 % of the time on a 3.9k-tet region)
SLACK_CHECK_EVERY = 25


def _water_level(lam: Array, c: Array) -> Array:
    """``u`` with ``Σ_i max(u - λ_i, 0) = c`` (λ (m, d) ascending, c (m,) >= 0)."""
    m, d = lam.shape
    csum = np.cumsum(lam, axis=1)
    j = np.arange(1, d + 1)
    cand = (c[:, None] + csum) / j  # the level if the j smallest are raised
    nxt = np.concatenate([lam[:, 1:], np.full((m, 1), np.inf)], axis=1)
    valid = (cand >= lam) & (cand <= nxt)
    first = np.argmax(valid, axis=1)
    return cast(Array, cand[np.arange(m), first])


def prox_slack_min(Y: Array, tau: Array, R: Array, c: Array, *,
                   fixed_s: bool = False) -> tuple[Array, Array, Array]:
    """Prox of ``c ξ`` over ``{(Z, T, ξ) : λmin(sym(Rᵀ Z)) >= T - ξ, ξ >= 0}``, per element.

    Minimises ``c_j ξ_j + ½ ||Z_j - Y_j||² + ½ (T_j - τ_j)²`` (with ``fixed_s``: ``T_j = τ_j`` is a
    bound, not a variable). Derivation: in the eigenbasis ``P`` of ``S = sym(Rᵀ Y)`` (eigenvalues λ)
    the optimal ``Z`` is ``R (P diag(max(λ, u)) Pᵀ + skew(Rᵀ Y))`` for the level ``u = T - ξ``; for a
    given ``u``, ``T = max(u, τ - c)``. The level minimises ``½ Σ_i (u - λ_i)_+² + g(u)`` with
    ``g'(u) = max(-c, u - τ)``: if ``Σ_i (τ - c - λ_i)_+ >= c`` the level solves
    ``Σ_i (u - λ_i)_+ = c`` and ``ξ = τ - c - u > 0``; otherwise ``ξ = 0`` and ``(Z, T)`` is the plain
    projection onto ``λmin >= T``. With ``fixed_s`` the threshold is ``Σ_i (τ - λ_i)_+ >= c`` and
    ``ξ = τ - u``.

    Parameters
    ----------
    Y : ndarray, shape (m, d, d)
    tau : ndarray, shape (m,)
    R : ndarray, shape (m, d, d)
        Rotations (the anchors).
    c : ndarray, shape (m,)
        Weight of each slack (>= 0).
    fixed_s : bool

    Returns
    -------
    Z : ndarray, shape (m, d, d)
    T : ndarray, shape (m,)
    xi : ndarray, shape (m,)
    """
    B, S, idx = anchored_split(Y, tau, R)
    Z = Y.copy()
    T = tau.copy()
    xi = np.zeros(len(Y))
    if idx.size == 0:
        return Z, T, xi
    lam, P = np.linalg.eigh(S[idx])
    ti, ci = tau[idx], c[idx]
    top = ti if fixed_s else ti - ci  # the level above which no slack is paid
    slacked = np.sum(np.maximum(top[:, None] - lam, 0.0), axis=1) >= ci
    u = np.empty(idx.size)
    t_new = ti.copy()
    if slacked.any():
        u[slacked] = _water_level(lam[slacked], ci[slacked])
        if not fixed_s:
            t_new[slacked] = top[slacked]
    plain = ~slacked
    if plain.any():
        if fixed_s:
            u[plain] = ti[plain]
        else:
            _, u[plain] = _hypograph_of_min(lam[plain], ti[plain])
            t_new[plain] = u[plain]
    xi[idx] = np.maximum(t_new - u, 0.0)
    anchored_rebuild(Z, R, B, idx, P, np.maximum(lam, u[:, None]))
    T[idx] = t_new
    return Z, T, xi


def map_slack(A: Array, R: Array, kind: str, k: float, t2_fixed: float | None = None) -> Array:
    """The least σmin slack of differentials ``A`` (m, d, d) under anchors ``R``, per element (m,).

    ``max(0, t2* - λmin(sym(Rᵀ A)))`` with the best scalars for ``A``: bcd ``t2 = σmax/k``; bsi the
    global scale ``s = max σmax / k``, ``t2 = s/k``; bi the constant ``t2_fixed``.
    """
    B = np.swapaxes(R, 1, 2) @ A
    lam_min = np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, 1, 2)))[:, 0]
    if kind == "bi":
        t2 = np.full(len(A), float(t2_fixed if t2_fixed is not None else 1.0 / k))
    else:
        smax = np.linalg.svd(A, compute_uv=False)[:, 0]
        t2 = smax / k if kind == "bcd" else np.full(len(A), smax.max() / k**2)
    return cast(Array, np.maximum(t2 - lam_min, 0.0))


class AdmmPhase1(AdmmLoop):
    """Phase-I ADMM on the structure of the main problem (energies dropped, slacks added).

    Keeps its own copies, duals and ρ across phase-I iterations (re-anchorings), like the main solver;
    the iteration is the main solver's (:class:`~.loop.AdmmLoop`) with the slack prox as the σmin copy's
    z-update.
    """

    fuses_updates = False  # the σmin copy's z-update is the slack prox, not the fused pass's projection

    def __init__(self, problem: StructuredProblem, options: AdmmOptions | None = None,
                 max_iters: int = 3000) -> None:
        super().__init__(problem, options)
        if self.kind == "eqc":
            raise ValueError("eqc needs no phase-I (tau is free)")
        self.max_iters = max_iters
        # The slacks are summed unweighted; in the main solver's volume-weighted norm the price of slack j in
        # its prox would be 1/(ρ w_j), spread over the tets' volume range (10³ on the bunny), and the duals of
        # the small tets must grow by that much: measured, the primal residual stalled at 0.4 % after 3,000
        # iterations on a 3.9k-tet bunny region. Phase-I uses the unweighted norm instead (the consensus
        # A = Z_c holds either way): one price c = 1/ρ for every slack, ρ fixed (no residual balancing).
        self.vol = self.w
        self.ball_w = self.vol
        self.w = np.ones_like(self.w)
        self.w9 = np.ones_like(self.w9)  # before the first use of DtW, which is built from it
        self.L = (self.DtW @ self.D).tocsr()
        self.rho = float(self.opt.rho) if self.opt.rho is not None else PHASE1_RHO
        self.adapt = 0
        if not self.fixed_cols.size:
            # translations do not change A: pin the first vertex (L alone is singular)
            self.fixed_cols = np.arange(self.d)
            self._fixed_parts = []
            self.free = np.arange(self.d, self.N)
        self.last_slack: Array | None = None
        self._k_work = self.k

    def _system(self) -> sp.csr_matrix:
        return (self.rho * self.n_c * self.L).tocsr()

    def _pinned_values(self, x: Array) -> Array:
        return self._fixed_values() if self._fixed_parts else x[self.fixed_cols].copy()

    def _slack_of(self, A: Array, R: Array, k: float) -> Array:
        t2_fixed = (1.0 + self.opt.margin) ** 2 / k if self.kind == "bi" else None
        return map_slack(A, R, self.kind, k, t2_fixed)

    def _project(self, run: Run, Y1: Array, s1: Array, Y2: Array, s2: Array) -> tuple[Array, Array, Array, Array]:
        Z1, T1 = self._project_sigma_max(run, Y1, s1)
        slack_step = phase1_kernels.prox_slack_min3 if run.use_kernels else prox_slack_min
        Z2, T2, _ = slack_step(Y2, s2, run.R, 1.0 / (self.rho * self.w), fixed_s=run.fixed_bounds)
        return Z1, T1, Z2, T2

    def _check(self, run: Run, it: int) -> bool:
        """The map's own slack every :data:`SLACK_CHECK_EVERY` iterations, then the residual test."""
        if it % SLACK_CHECK_EVERY == 0 or it >= run.max_iters:
            slack = self._slack_of(run.A, run.R, self._k_work)
            if not slack.any() and np.all(np.linalg.det(run.A) > 0):
                return True  # the map itself is feasible: that is all phase-I is for
        return super()._check(run, it)

    def solve(self) -> dict[str, Any]:
        """Run phase-I ADMM for the current anchors; write ``x``; return stats (objective: total slack)."""
        t0 = time.perf_counter()
        self._k_work = self.bound.k_value() * (1.0 - self.opt.margin)  # the main ADMM's bound
        self.k = self._k_work * (1.0 - PHASE1_MARGIN)
        x, fixed_vals = self._load_start()
        R = np.asarray(self.fmap.anchor.value, dtype=float)
        A = (self.D @ x).reshape(self.m, self.d, self.d)
        slack = self._slack_of(A, R, self._k_work)
        if not slack.any():
            self.last_slack = slack
            return self._stats(x, slack, "optimal", 0, t0, 0.0, 0.0)
        run = self._new_run(x, fixed_vals, np.zeros(self.N), self.max_iters)
        status, it = self._loop(run)
        slack = self._slack_of(run.A, R, self._k_work)
        self.last_slack = slack
        return self._stats(x, slack, status, it, t0, run.r_pri, run.r_dual)

    def _stats(self, x: Array, slack: Array, status: str, it: int, t0: float, r_pri: float,
               r_dual: float) -> dict[str, Any]:
        self.total_iterations += it
        self.x = x
        self.p.x.value = x.copy()
        bound = self.bound
        if bound.scale is not None and self.theta is not None:
            bound.scale.value = float(cast(float, self.theta))
        return {"status": status, "objective": float(slack.sum()), "iterations": it,
                "time": time.perf_counter() - t0, "primal_residual": r_pri, "dual_residual": r_dual,
                "rho": self.rho, "violating": int(np.count_nonzero(slack))}
