"""Phase-I inside SINGVAL_ADMM: the slack prox against CVXPY, and the phase-I verdicts against Clarabel's."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import singval as sv
from singval.constraints import bcd, positions
from singval.energies import arap
from singval.errors import InfeasibleError
from singval.maps import SimplicialMap
from singval.mesh import bar
from singval.solvers.admm.phase1 import map_slack, prox_slack_min


def cvx_prox(Y, tau, R, c, fixed_s):
    Z = cp.Variable((3, 3))
    xi = cp.Variable(nonneg=True)
    T = tau if fixed_s else cp.Variable()
    obj = c * xi + 0.5 * cp.sum_squares(Z - Y) + (0 if fixed_s else 0.5 * cp.square(T - tau))
    prob = cp.Problem(cp.Minimize(obj), [sv.sigma_min(Z, anchor=R) >= T - xi])
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    return Z.value, float(tau if fixed_s else T.value), float(xi.value)


CASES = [(seed, c, fixed) for seed in range(4) for c in (0.02, 0.4, 3.0) for fixed in (False, True)]


@pytest.mark.parametrize("seed,c,fixed", CASES)
def test_slack_prox_matches_cvxpy(seed, c, fixed):
    rng = np.random.default_rng(seed)
    Y = rng.standard_normal((1, 3, 3))
    R = Rotation.random(random_state=seed).as_matrix()[None]
    tau = np.array([rng.uniform(0.0, 2.0)])
    Z, T, xi = prox_slack_min(Y, tau, R, np.array([c]), fixed_s=fixed)
    Zr, Tr, xir = cvx_prox(Y[0], tau[0], R[0], c, fixed)
    np.testing.assert_allclose(Z[0], Zr, atol=2e-5)
    assert T[0] == pytest.approx(Tr, abs=2e-5)
    assert xi[0] == pytest.approx(xir, abs=2e-5)
    # the returned point is in the set (independent check by eigvalsh)
    B = R[0].T @ Z[0]
    assert np.linalg.eigvalsh(0.5 * (B + B.T))[0] >= T[0] - xi[0] - 1e-10 and xi[0] >= 0


def test_slack_prox_branches_and_feasible_points():
    """A feasible point is untouched; a tiny weight pays slack (ξ > 0), a huge one is the plain projection."""
    R = np.eye(3)[None].repeat(2, 0)
    Y = np.stack([np.eye(3), np.diag([0.1, 1.0, 1.0])])
    tau = np.array([0.5, 1.0])
    Z, T, xi = prox_slack_min(Y, tau, R, np.array([1.0, 1e-3]))
    np.testing.assert_array_equal(Z[0], np.eye(3))
    assert xi[0] == 0 and T[0] == 0.5
    # element 1: λ = (0.1, 1, 1), τ = 1, c = 1e-3: level u = 0.1 + c, T = τ - c, ξ = T - u
    assert xi[1] == pytest.approx(1.0 - 1e-3 - (0.1 + 1e-3))
    Z, T, xi = prox_slack_min(Y[1:], tau[1:], R[1:], np.array([1e3]))
    assert xi[0] == 0.0  # plain hypograph projection: (0.1 + 1) / 2 = 0.55 = T
    assert T[0] == pytest.approx(0.55)
    np.testing.assert_allclose(np.linalg.eigvalsh(Z[0]), [0.55, 1.0, 1.0])


def test_map_slack_is_the_least_bcd_slack():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((20, 3, 3))
    R = Rotation.random(20, random_state=2).as_matrix()
    k = 2.0
    xi = map_slack(A, R, "bcd", k)
    for j in range(20):
        s = np.linalg.svd(A[j], compute_uv=False)
        B = R[j].T @ A[j]
        assert xi[j] == pytest.approx(max(0.0, s[0] / k - np.linalg.eigvalsh(0.5 * (B + B.T))[0]))


def twisted_bar(k, twist_deg):
    """A 5×2×2 bar with its ends held, the far end rotated by ``twist_deg`` about the bar's axis; bcd(k)."""
    V, T = bar(5, 2, 2)
    lo = np.flatnonzero(V[:, 0] == V[:, 0].min())
    hi = np.flatnonzero(V[:, 0] == V[:, 0].max())
    rot = Rotation.from_rotvec([np.radians(twist_deg), 0, 0]).as_matrix()
    c = V[hi].mean(0)
    fmap = SimplicialMap(V, T)  # starts at the rest shape: identity anchors
    cons = bcd(fmap, k) + positions(fmap, lo, V[lo]) + positions(fmap, hi, (V[hi] - c) @ rot.T + c + [0.5, 0, 0])
    return fmap, cp.Problem(cp.Minimize(arap(fmap)), cons)


def phase1_run(solver, k, twist, **kw):
    fmap, prob = twisted_bar(k, twist)
    if solver == "SINGVAL_ADMM":
        kw["solver_options"] = {"phase1_solver": "SINGVAL_ADMM"}  # its own phase-I even on a small problem
    try:
        res = sv.solve(prob, solver=solver, phase1="always", max_iters=1, **kw)
    except InfeasibleError as exc:
        return fmap, None, exc
    return fmap, res, None


def bcd_distortion(fmap):
    A = fmap.differentials()
    s = np.linalg.svd(A, compute_uv=False)
    return float(np.max(s[:, 0] / s[:, -1])), int(np.sum(np.linalg.det(A) <= 0))


@pytest.mark.parametrize("k,twist", [(1.6, 100.0), (2.5, 170.0)])
def test_admm_phase1_and_clarabel_agree_on_a_feasible_case(k, twist):
    """Identity anchors are infeasible for the twist; both phase-I reach zero slack and certify by SVD."""
    first = {}
    for solver in ("CLARABEL", "SINGVAL_ADMM"):
        fmap, res, exc = phase1_run(solver, k, twist)
        assert exc is None, exc
        assert res.phase1_slack is not None and res.phase1_slack <= 1e-6 * len(fmap.T)
        dist, flips = bcd_distortion(fmap)
        assert flips == 0 and dist <= k * (1 + 1e-4)
        p1 = [r for r in res.iterations if r.phase == "phase1"]
        assert len(p1) >= 2  # identity anchors were infeasible: phase-I had work to do
        first[solver] = p1[0]
    # the first phase-I step solves the same convex problem (same anchors): the ADMM's map slack is at
    # least Clarabel's optimum and close to it; the ADMM compiled nothing (its own phase-I, not CVXPY's)
    assert first["CLARABEL"].objective * (1 - 1e-6) <= first["SINGVAL_ADMM"].objective
    assert first["SINGVAL_ADMM"].objective == pytest.approx(first["CLARABEL"].objective, rel=1e-2)
    assert first["SINGVAL_ADMM"].compile_time == 0.0 and first["CLARABEL"].compile_time > 0.0


def test_truly_infeasible_bcd_raises_with_the_slack_like_clarabel():
    """Ends rotated by 170° with k = 1.05: no map exists; both phase-I stop with a positive slack."""
    slacks = {}
    for solver in ("CLARABEL", "SINGVAL_ADMM"):
        _, res, exc = phase1_run(solver, 1.05, 170.0)
        assert res is None and isinstance(exc, InfeasibleError)
        assert exc.slack is not None and exc.slack > 0
        slacks[solver] = exc.slack
    # the ADMM's slack is that of its map (an upper bound of the convex optimum Clarabel reports per step);
    # both re-anchored phase-I runs end in the same range
    assert slacks["SINGVAL_ADMM"] == pytest.approx(slacks["CLARABEL"], rel=1e-2)


@pytest.mark.parametrize("min_elements, in_admm", [(None, True), (10**6, False)])
def test_auto_phase1_follows_the_crossover(min_elements, in_admm):
    """SINGVAL_ADMM's default phase-I rule: in the ADMM from PHASE1_ADMM_MIN_ELEMENTS elements (0 since the measured
    crossover: every size), below it Clarabel (a CVXPY compile, compile_time > 0); certified by SVD either way."""
    from singval.solvers.admm.backend import PHASE1_ADMM_MIN_ELEMENTS

    fmap, prob = twisted_bar(1.6, 100.0)
    assert len(fmap.T) >= PHASE1_ADMM_MIN_ELEMENTS and len(fmap.T) < 10**6  # 24 tets: the default rule's side
    opts = {} if min_elements is None else {"phase1_min_elements": min_elements}
    res = sv.solve(prob, solver="SINGVAL_ADMM", phase1="always", max_iters=1, solver_options=opts)
    p1 = [r for r in res.iterations if r.phase == "phase1"]
    assert p1 and all((r.compile_time == 0.0) is in_admm for r in p1)
    assert bcd_distortion(fmap)[0] <= 1.6 * (1 + 1e-4)
