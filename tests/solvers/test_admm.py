"""SINGVAL_ADMM: closed-form projections against CVXPY, whole problems against Clarabel, clear refusals."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import singval as sv
from singval.apps.deformation import deform
from singval.apps.handles import Handle, select_vertices
from singval.apps.quasiconformal import extremal_quasiconformal
from singval.constraints import bcd, positions
from singval.energies import arap, lscm
from singval.errors import SolverError
from singval.maps import SimplicialMap
from singval.mesh import bar, square
from singval.solvers.admm.projections import project_anchored_min, project_ball, project_sigma_max_epigraph


def cvx_projection(Y, t, constraint):
    Z = cp.Variable(Y.shape)
    s = cp.Variable()
    prob = cp.Problem(cp.Minimize(cp.sum_squares(Z - Y) + cp.square(s - t)), constraint(Z, s))
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    return Z.value, float(s.value)


@pytest.mark.parametrize("seed", range(6))
def test_sigma_max_epigraph_projection_matches_cvxpy(seed):
    rng = np.random.default_rng(seed)
    Y = rng.standard_normal((1, 3, 3)) * 1.5
    t = np.array([rng.uniform(-1.0, 2.0)])
    Z, tp = project_sigma_max_epigraph(Y, t)
    Zr, tr = cvx_projection(Y[0], t[0], lambda Z, s: [sv.sigma_max(Z) <= s])
    np.testing.assert_allclose(Z[0], Zr, atol=1e-5)
    assert tp[0] == pytest.approx(tr, abs=1e-5)
    Zf, _ = project_sigma_max_epigraph(Y, np.array([0.8]), fixed_t=True)
    U, s, Vt = np.linalg.svd(Y[0])
    np.testing.assert_allclose(Zf[0], U @ np.diag(np.minimum(s, 0.8)) @ Vt, atol=1e-10)


@pytest.mark.parametrize("seed", range(6))
def test_anchored_min_projection_matches_cvxpy(seed):
    rng = np.random.default_rng(100 + seed)
    Y = rng.standard_normal((1, 3, 3))
    R = Rotation.random(random_state=seed).as_matrix()[None]
    s0 = np.array([rng.uniform(-0.5, 1.5)])
    Z, sp_ = project_anchored_min(Y, s0, R)
    Zr, sr = cvx_projection(Y[0], s0[0], lambda Z, s: [sv.sigma_min(Z, anchor=R[0]) >= s])
    np.testing.assert_allclose(Z[0], Zr, atol=1e-5)
    assert sp_[0] == pytest.approx(sr, abs=1e-5)


def test_ball_projection_and_feasible_points_are_untouched():
    rng = np.random.default_rng(3)
    Y = rng.standard_normal((5, 3, 3))
    w = np.full(5, 0.2)
    Z = project_ball(Y, w, 0.5)
    assert np.sum(w * np.sum(Z * Z, axis=(1, 2))) == pytest.approx(0.5)
    np.testing.assert_allclose(Z / np.linalg.norm(Z), Y / np.linalg.norm(Y))
    Ysmall = 0.1 * np.eye(3)[None].repeat(4, 0)
    Z1, t1 = project_sigma_max_epigraph(Ysmall, np.ones(4))
    np.testing.assert_array_equal(Z1, Ysmall)
    Z2, s2 = project_anchored_min(np.eye(3)[None].repeat(4, 0), np.full(4, 0.5), np.eye(3)[None].repeat(4, 0))
    np.testing.assert_array_equal(s2, 0.5)


def bend(V):
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)))
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)))
    return [Handle(lo, V[lo]), Handle(hi, V[hi] + [0.0, 1.5, 0.0])]


@pytest.mark.parametrize("kind,k", [("bcd", 1.3), ("bi", 1.25)])
def test_admm_matches_clarabel_on_small_deformations(kind, k):
    V, T = bar(5, 2, 2)
    runs = {s: deform(V, T, bend(V), energy="arap", constraint=kind, k=k, init="aaap", solver=s, max_iters=15,
                      tol=0.0) for s in ("CLARABEL", "SINGVAL_ADMM")}
    ref, ours = runs["CLARABEL"], runs["SINGVAL_ADMM"]
    assert ours.status == "certified" and ref.status == "certified"
    assert ours.objective == pytest.approx(ref.objective, rel=1e-4)
    assert ours.certificate.flips == 0
    assert ours.certificate.worst_violation <= 1e-4


def test_admm_from_infeasible_anchors_ends_certified_and_phase1_goes_to_a_conic_solver():
    V, T = bar(5, 2, 2)
    # identity anchors exclude every bcd(1.3) map here (Clarabel reports infeasible)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="rest", solver="SINGVAL_ADMM")
    assert res.status == "certified"
    assert res.certificate.distortion.max() <= 1.3 * (1 + 1e-4)
    forced = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="rest", solver="SINGVAL_ADMM",
                    phase1="always")
    assert forced.extra["phase1_slack"] is not None and forced.status == "certified"
    assert forced.objective == pytest.approx(res.objective, rel=1e-3)


def test_admm_eqc_matches_clarabel():
    V, T = square(5)
    corners = np.flatnonzero(np.all((V.min(0) == V) | (V.max(0) == V), axis=1))
    rng = np.random.default_rng(0)
    h = [Handle(corners, V[corners] + 0.25 * rng.standard_normal((4, 2)))]
    ks = {s: extremal_quasiconformal(V, T, h, solver=s, init="aaap").extra["final_k"]
          for s in ("CLARABEL", "SINGVAL_ADMM")}
    assert ks["SINGVAL_ADMM"] == pytest.approx(ks["CLARABEL"], rel=5e-3)


def test_unsupported_terms_are_named():
    V, T = bar(3, 2, 2)
    fmap = SimplicialMap(V, T)
    prob = cp.Problem(cp.Minimize(lscm(fmap)), bcd(fmap, 2.0))
    with pytest.raises(SolverError, match="objective term"):
        sv.solve(prob, solver="SINGVAL_ADMM")
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, 2.0) + [cp.norm(fmap.x) <= 100])
    with pytest.raises(SolverError, match="does not support the constraint"):
        sv.solve(prob, solver="SINGVAL_ADMM")
    X = cp.Variable((3, 3))
    with pytest.raises(SolverError, match="SINGVAL_ADMM"):
        sv.solve(cp.Problem(cp.Minimize(cp.sum_squares(X)), [sv.sigma_max(X) <= 1]), solver="SINGVAL_ADMM")
    idx = np.array([0])
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, 2.0) + positions(fmap, idx, V[idx]))
    res = sv.solve(prob, solver="SINGVAL_ADMM")  # the supported structure solves
    assert res.solver == "SINGVAL_ADMM"


@pytest.mark.skipif(not __import__("singval.solvers.admm.kernels", fromlist=["AVAILABLE"]).AVAILABLE,
                    reason="numba not installed")
@pytest.mark.parametrize("fixed", [False, True])
def test_numba_kernels_equal_the_numpy_projections(fixed):
    from singval.solvers.admm import kernels

    rng = np.random.default_rng(7)
    m = 300
    Y = rng.standard_normal((m, 3, 3))
    t = rng.uniform(-0.5, 3.0, m)
    s = rng.uniform(-1.0, 1.5, m)
    R = Rotation.random(m, random_state=8).as_matrix()
    Z1, t1 = project_sigma_max_epigraph(Y, t, fixed_t=fixed)
    Z2, t2 = kernels.project_sigma_max_epigraph3(Y, t, fixed)
    np.testing.assert_allclose(Z2, Z1, atol=1e-12)
    np.testing.assert_allclose(t2, t1, atol=1e-12)
    Z1, s1 = project_anchored_min(Y, s, R, fixed_s=fixed)
    Z2, s2 = kernels.project_anchored_min3(Y, s, R, fixed)
    np.testing.assert_allclose(Z2, Z1, atol=1e-12)
    np.testing.assert_allclose(s2, s1, atol=1e-12)


def test_polish_with_clarabel_takes_one_accurate_last_step():
    V, T = bar(5, 2, 2)
    kw = dict(energy="arap", constraint="bcd", k=1.3, init="aaap", max_iters=15, tol=0.0)
    plain = deform(V, T, bend(V), solver="SINGVAL_ADMM", **kw)
    polished = deform(V, T, bend(V), solver="SINGVAL_ADMM", preset="high", **kw)  # polish="auto" -> Clarabel
    last = polished.iterations[-1]
    assert last["phase"] == "polish" and last["status"] == "optimal"
    assert "polish" not in [r["phase"] for r in plain.iterations]
    assert polished.status == "certified" and polished.certificate.flips == 0
    # an interior-point solve of the last convex problem: the bound holds to ~1e-8, not just ADMM's 2e-5
    assert polished.certificate.distortion.max() <= 1.3 * (1 + 1e-7)
    assert polished.objective <= plain.objective * (1 + 1e-6)  # one more (exact) descent step



def test_an_inaccurate_admm_point_that_breaks_the_bounds_is_redone_with_clarabel(monkeypatch):
    from singval.solvers.admm.backend import AdmmSession

    real = AdmmSession.solve
    calls = []

    def flaky(self, phase1=False):
        info = real(self, phase1)
        calls.append(info.status)
        if len(calls) == 2:  # push the map off its handles, as an ADMM stopped early could leave it
            for v in self.rewriter.problem.variables():
                v.value = v.value * 1.05
            info.status = "optimal_inaccurate"
        return info

    monkeypatch.setattr(AdmmSession, "solve", flaky)
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver="SINGVAL_ADMM",
                 max_iters=10, tol=0.0)
    last = res.iterations[-1]
    assert len(calls) == 2 and last["phase"] == "polish" and last["status"] == "optimal"
    assert res.status == "certified" and res.certificate.flips == 0
    assert res.certificate.distortion.max() <= 1.3 * (1 + 1e-6)


def test_an_admm_infeasible_call_from_a_feasible_start_is_redone_with_clarabel(monkeypatch):
    """The ADMM stopping at its cap with a large primal residual reports 'infeasible_inaccurate'; from a start
    that meets the bounds the problem is feasible, so the loop takes the step with Clarabel instead of
    raising (the decimated bunny's f_init stage did this)."""
    from singval.solvers.admm.backend import AdmmSession

    real = AdmmSession.solve
    calls = []

    def gives_up(self, phase1=False):
        info = real(self, phase1)
        calls.append(info.status)
        info.status = "infeasible_inaccurate"
        return info

    V, T = bar(5, 2, 2)
    start = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver="CLARABEL",
                   max_iters=1)
    assert start.status == "certified"
    monkeypatch.setattr(AdmmSession, "solve", gives_up)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init=start.U, solver="SINGVAL_ADMM",
                 max_iters=10, tol=0.0)
    phases = [(r["phase"], r["status"]) for r in res.iterations]
    assert len(calls) == 1 and phases[-1] == ("polish", "optimal"), phases
    assert res.status == "certified" and res.certificate.flips == 0
    assert res.certificate.distortion.max() <= 1.3 * (1 + 1e-6)


def test_bcd_starts_strictly_inside_both_copies():
    """bcd's initial θ lies in [σmax, k σmin] for an element below the bound (t1 = θ, t2 = θ/k), so both copies'
    projections leave the map as it is (σmax epigraph, and the anchored σmin set with the polar rotation as
    anchor); for an element over the bound it is σmax, the tight end of the σmax copy (numpy SVD throughout)."""
    from singval.solvers.admm.scalars import initial_theta

    k = 2.0
    rng = np.random.default_rng(5)
    R = Rotation.random(6, random_state=6).as_matrix()
    S = np.stack([np.diag(d) for d in ([1.0, 0.9, 0.8], [1.5, 1.0, 0.9], [1.0, 1.0, 1.0], [3.0, 1.0, 0.5],
                                       [1.2, 1.1, 0.7], [1.8, 1.0, 1.0])])
    A = R @ S + 1e-3 * rng.standard_normal((6, 3, 3))
    s = np.linalg.svd(A, compute_uv=False)
    theta = initial_theta("bcd", s, k)
    inside = s[:, 0] <= k * s[:, -1]
    assert inside.tolist() == [True, True, True, False, True, True]
    np.testing.assert_allclose(theta[inside], np.sqrt(s[inside, 0] * k * s[inside, -1]), rtol=1e-14)
    assert np.array_equal(theta[~inside], s[~inside, 0])
    # strictly inside: a map 1e-6 larger or smaller (an ADMM step's size) is still left as it is by both projections
    U, _, Vt = np.linalg.svd(A[inside])
    polar = U @ Vt
    for f in (1 + 1e-6, 1 - 1e-6):
        Y = f * A[inside]
        Z1, t1 = project_sigma_max_epigraph(Y, theta[inside])
        Z2, _ = project_anchored_min(Y, theta[inside] / k, polar)
        np.testing.assert_array_equal(Z1, Y)
        np.testing.assert_array_equal(Z2, Y)
        np.testing.assert_array_equal(t1, theta[inside])
