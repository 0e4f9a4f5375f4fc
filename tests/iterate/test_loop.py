"""The re-anchoring loop: monotone, convergent, certified, phase-I, solver agreement."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import singval as sv
from singval.errors import InfeasibleError


def rot_z(deg):
    return Rotation.from_euler("z", deg, degrees=True).as_matrix()


def geodesic_problem(Ga, Gb, n):
    """Discrete geodesic (paper eq. 21): n Σ ||R_{i+1} - R_i||², σmin(R_i) >= 1, linear start."""
    inner = cp.Variable((n - 1, 3, 3))
    t = np.arange(1, n)[:, None, None] / n
    inner.value = (1 - t) * Ga + t * Gb
    A0 = inner.value
    anchor = sv.Anchor(value=sv.project_to_rotations(A0), expr=inner)
    chain = [cp.Constant(Ga)] + [inner[i] for i in range(n - 1)] + [cp.Constant(Gb)]
    energy = n * sum(cp.sum_squares(chain[i + 1] - chain[i]) for i in range(n))
    return cp.Problem(cp.Minimize(energy), [sv.sigma_min(inner, anchor=anchor) >= 1]), inner


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_geodesic_is_monotone_certified_and_matches_slerp(solver):
    Ga = np.eye(3)
    Gb = Rotation.from_rotvec([0.3, -1.2, 1.5]).as_matrix()
    n = 6
    prob, inner = geodesic_problem(Ga, Gb, n)
    res = sv.solve(prob, solver=solver, preset="high" if solver == "SCS" else "default")
    hist = np.array(res.objective_history)
    assert res.status == "converged"
    assert res.n_iterations <= 30
    assert np.all(np.diff(hist) <= 1e-7 * max(1.0, abs(hist[0])))
    cert = sv.certify(inner.value, sigma_min=1.0, orientation=True)
    assert cert.sigma_min.min() >= 1 - 1e-6 and cert.flips == 0
    key = Rotation.from_matrix(np.stack([Ga, Gb]))
    ref = Slerp([0, 1], key)(np.arange(1, n) / n).as_matrix()
    ang = sv.rotations.geodesic_angle(sv.project_to_rotations(inner.value), ref)
    assert np.degrees(ang).max() < (1e-4 if solver == "CLARABEL" else 1e-2)


def test_scs_and_clarabel_agree_on_the_objective():
    values = {}
    for solver in ("CLARABEL", "SCS"):
        prob, _ = geodesic_problem(np.eye(3), rot_z(100), 4)
        values[solver] = sv.solve(prob, solver=solver, preset="high").objective
    assert values["SCS"] == pytest.approx(values["CLARABEL"], rel=1e-5)


def test_anchored_energy_decreases_monotonically():
    """ARAP-style: Σ ||X_j - R_j||² with R an Anchor on X (local/global), X_j e1 fixed, σmax <= 1.2."""
    rng = np.random.default_rng(0)
    m = 15
    cols = rng.standard_normal((m, 3))
    cols *= rng.uniform(0.6, 1.1, (m, 1)) / np.linalg.norm(cols, axis=1, keepdims=True)
    X = cp.Variable((m, 3, 3))
    R = sv.Anchor(shape=(m, 3, 3), expr=X)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - R)), [X[:, :, 0] == cols, sv.sigma_max(X) <= 1.2])
    res = sv.solve(prob, solver="CLARABEL", tol=1e-9, max_iters=60)
    hist = np.array(res.objective_history)
    assert len(hist) >= 3
    assert np.all(np.diff(hist) <= 1e-8)
    assert hist[-1] < hist[0]
    assert sv.certify(X.value, sigma_max=1.2).ok
    # the final anchors are the polar rotations of the final matrices
    np.testing.assert_allclose(R.value, sv.project_to_rotations(X.value), atol=1e-9)


def infeasible_start_problem(m, seed=0, fixed=1, bound=1.0):
    """Targets rotated by 170° with their first ``fixed`` columns imposed: identity anchors exclude every
    feasible point."""
    rng = np.random.default_rng(seed)
    axes = rng.standard_normal((m, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    T = Rotation.from_rotvec(np.radians(170) * axes).as_matrix() * 1.5
    X = cp.Variable((m, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)),
                      [X[:, :, :fixed] == T[:, :, :fixed], sv.sigma_min(X) >= bound])
    return prob, X, T


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_phase1_repairs_infeasible_identity_anchors(solver):
    prob, X, T = infeasible_start_problem(6)
    with pytest.raises(InfeasibleError):
        sv.solve(prob, solver=solver, phase1="never")
    res = sv.solve(prob, solver=solver)
    assert res.phase1_slack is not None
    assert any(r.phase == "phase1" for r in res.iterations)
    cert = sv.certify(X.value, sigma_min=1.0, orientation=True)
    assert cert.sigma_min.min() >= 1 - 1e-5 and cert.flips == 0
    assert res.objective == pytest.approx(0.0, abs=1e-4)  # the target itself is feasible


def test_truly_infeasible_bounds_raise_with_the_slack():
    X = cp.Variable((2, 3, 3))
    prob = cp.Problem(cp.Minimize(0), [sv.sigma_max(X) <= 0.5, sv.sigma_min(X) >= 1.0])
    with pytest.raises(InfeasibleError) as info:
        sv.solve(prob, solver="CLARABEL")
    assert info.value.slack is not None and info.value.slack > 0.4


def test_solve_method_and_result_fields():
    prob, inner = geodesic_problem(np.eye(3), rot_z(60), 3)
    value = prob.solve(method="singval", solver="CLARABEL")
    assert isinstance(value, float)  # CVXPY's convention: solve() returns the optimal value
    res = prob.solver_stats.extra_stats["singval"]
    assert isinstance(res, sv.Result) and prob.singval_result is res
    assert prob.value == pytest.approx(value) and value == pytest.approx(res.objective)
    assert prob.status == "optimal" and prob.solver_stats.num_iters == res.n_iterations
    rec = res.iterations[0]
    assert rec.compile_time > 0 and rec.solve_time > 0 and rec.solver_iterations > 0
    assert set(res.totals()) == {"rewrite_time", "compile_time", "solve_time", "reanchor_time"}
    assert len(res.anchors) == 1
    assert res.certificate.sigma_min >= 1 - 1e-6


def test_an_inaccurate_point_that_breaks_the_bounds_is_not_accepted(monkeypatch):
    """A solver that returns 'optimal_inaccurate' with a point outside the bounds (as a first-order
    method at its iteration limit can): the loop keeps the last point that met them."""
    from singval.solvers.cvxpy_backend import CvxpySession
    from singval.solvers.direct import DirectSession

    rng = np.random.default_rng(3)
    T = rng.standard_normal((6, 3, 3)) * 2
    X = cp.Variable((6, 3, 3))
    anchor = sv.Anchor(value=sv.project_to_rotations(T), expr=X)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)),
                      [sv.sigma_max(X) <= 1.5, sv.sigma_min(X, anchor=anchor) >= 0.5])
    calls = []

    def flaky(real):
        def solve(self, phase1=False):
            info = real(self, phase1)
            calls.append(info.status)
            if len(calls) == 2:  # the second solve: push the point out of the sigma_max bound
                X.value = X.value * 1.3
                info.status = "optimal_inaccurate"
            return info
        return solve

    for cls in (CvxpySession, DirectSession):  # small problems go through DirectSession
        monkeypatch.setattr(cls, "solve", flaky(cls.solve))
    res = sv.solve(prob, solver="CLARABEL", max_iters=10, tol=0.0)
    assert res.status == "stalled" and "violating the bounds" in res.message
    cert = sv.certify(X.value, sigma_max=1.5, sigma_min=0.5, orientation=True)
    assert cert.ok, cert.summary()  # the first iterate, which met the bounds
    assert len(calls) == 2


def test_phase1_resumes_when_the_main_problem_is_still_infeasible(monkeypatch):
    """A slack target so loose that phase-I stops after one solve (slack > 0): the main problem is still
    infeasible there, so the loop carries on with phase-I instead of giving up."""
    import singval.iterate.phase1 as phase1_mod

    # two columns fixed: phase-I's first anchors leave the main problem infeasible
    prob, X, T = infeasible_start_problem(6, fixed=2, bound=1.4)
    res = sv.solve(prob, solver="CLARABEL", phase1_tol=1e6)
    phases = [r.phase for r in res.iterations]
    first = phases.index("phase1")
    assert "start" in phases[first:]  # infeasible after the first phase-I, then resumed
    assert sv.certify(X.value, sigma_min=1.4, orientation=True).ok
    assert res.objective == pytest.approx(0.0, abs=1e-4)

    monkeypatch.setattr(phase1_mod, "PHASE1_RESUMES", 0)
    prob, X, T = infeasible_start_problem(6, fixed=2, bound=1.4)
    with pytest.raises(InfeasibleError, match="after phase-I reached total slack"):
        sv.solve(prob, solver="CLARABEL", phase1_tol=1e6)
    # the variables hold phase-I's last point (a solved point: fixed columns in place), not None
    assert X.value is not None
    np.testing.assert_allclose(X.value[:, :, :2], T[:, :, :2], atol=1e-6)


def test_a_solver_failure_inside_phase1_reports_the_slack_reached(monkeypatch):
    """Clarabel failing numerically in a later phase-I solve (seen on the bunny) is a phase-I failure with
    the slack of the last solve that worked, not a bare solver crash."""
    from singval.errors import SolverError
    from singval.solvers.cvxpy_backend import CvxpySession
    from singval.solvers.direct import DirectSession

    prob, X, T = infeasible_start_problem(6)
    slacks = []

    def failing(real):
        def solve(self, phase1=False):
            if phase1 and slacks:
                raise SolverError("CLARABEL failed (simulated)", solver="CLARABEL")
            info = real(self, phase1)
            if phase1:
                slacks.append(info.objective)
            return info
        return solve

    for cls in (CvxpySession, DirectSession):  # small problems go through DirectSession
        monkeypatch.setattr(cls, "solve", failing(cls.solve))
    with pytest.raises(InfeasibleError, match="failed in phase-I iteration 1") as info:
        sv.solve(prob, solver="CLARABEL")
    assert info.value.slack == pytest.approx(slacks[0]) and slacks[0] > 0

