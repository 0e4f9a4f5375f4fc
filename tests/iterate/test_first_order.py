"""First-order solvers (SCS) in the loop: LMIs tightened inside, each step's map checked by SVD, a tighter redo."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import singval as sv
from singval.iterate import first_order
from singval.solvers.cvxpy_backend import FIRST_ORDER_MARGIN, CvxpyBackend


def clipped_problem(m=6, seed=1):
    """min ||X − T||² s.t. 0.5 <= σ(X_j) <= 1.5: the optimum clips T_j's singular values (det T_j > 0)."""
    rng = np.random.default_rng(seed)
    axes = rng.standard_normal((m, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R = Rotation.from_rotvec(np.radians(rng.uniform(20, 120, m))[:, None] * axes).as_matrix()
    T = R @ np.stack([np.diag(rng.choice([0.2, 0.35, 1.0, 2.0, 3.0], 3, replace=False)) for _ in range(m)])
    U, s, Vt = np.linalg.svd(T)
    X_star = U @ (np.clip(s, 0.5, 1.5)[..., None] * Vt)
    X = cp.Variable((m, 3, 3))
    anchor = sv.Anchor(value=sv.project_to_rotations(T), expr=X)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)),
                      [sv.sigma_max(X) <= 1.5, sv.sigma_min(X, anchor=anchor) >= 0.5])
    return prob, X, X_star


def test_scs_maps_lie_strictly_inside_the_bounds_by_the_margin():
    prob, X, X_star = clipped_problem()
    res = sv.solve(prob, solver="SCS")
    assert res.status == "converged"
    s = np.linalg.svd(X.value, compute_uv=False)
    margin = CvxpyBackend("SCS").bound_margin({"eps_abs": 1e-5, "eps_rel": 1e-5})
    assert margin == pytest.approx(FIRST_ORDER_MARGIN * 1e-5)
    # inside by (about) the margin, not on the bound to within SCS's eps
    assert s.max() <= 1.5 - 0.5 * margin and s.min() >= 0.5 + 0.5 * margin
    np.testing.assert_allclose(X.value, X_star, atol=5 * margin)  # the clipped SVD, up to the margin


def test_a_step_that_misses_the_bounds_is_redone_tighter(monkeypatch):
    """The second SCS solve returns a map 2% outside σmax <= 1.5: the loop redoes that step from the same
    anchors at eps/100 and carries on; the final map meets the bounds by numpy SVD."""
    from singval.solvers.cvxpy_backend import CvxpySession
    from singval.solvers.direct import DirectSession

    prob, X, X_star = clipped_problem()
    calls = []

    def flaky(real):
        def solve(self, phase1=False):
            info = real(self, phase1)
            calls.append(self.options["eps_abs"])
            if len(calls) == 2:
                X.value = X.value * 1.02
            return info
        return solve

    for cls in (CvxpySession, DirectSession):
        monkeypatch.setattr(cls, "solve", flaky(cls.solve))
    res = sv.solve(prob, solver="SCS")
    assert calls[2] == pytest.approx(1e-5 / first_order.TIGHTER_EPS_FACTOR)  # the redo of step 1
    assert all(c == pytest.approx(1e-5) for i, c in enumerate(calls) if i != 2)
    assert res.status == "converged"
    s = np.linalg.svd(X.value, compute_uv=False)
    assert s.max() <= 1.5 and s.min() >= 0.5
    np.testing.assert_allclose(X.value, X_star, atol=2e-3)


def test_clarabel_is_not_tightened():
    assert CvxpyBackend("CLARABEL").bound_margin({"tol_feas": 1e-8}) == 0.0
    assert CvxpyBackend("SCS").capabilities.first_order


def test_only_singular_value_bounds_make_a_step_redo():
    """A handle-like equality missed by 0.1 is not a bound (no redo: bar_l1cm redid every SCS step for that);
    σmax(X) = 1.6 against σmax <= 1.5 is, and its violation is σmax − 1.5 by numpy SVD."""
    from singval.lowering import Rewriter

    X = cp.Variable((2, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum(sv.sigma_max(X))), [X[0, 0, 0] == 5.0, sv.sigma_max(X) <= 1.5])
    rw = Rewriter(prob, anchor_mode="constant")
    X.value = np.stack([np.diag([1.2, 1.0, 1.0]), np.eye(3)])  # X[0,0,0] = 1.2: the equality is off by 3.8
    assert first_order.sigma_bound_violation(prob, rw) is None
    X.value = np.stack([np.diag([1.6, 1.0, 1.0]), np.eye(3)])
    s = np.linalg.svd(X.value, compute_uv=False).max()
    assert first_order.sigma_bound_violation(prob, rw) == pytest.approx((s - 1.5) / s)  # per element, relative


def test_a_crushed_element_that_breaks_its_bound_makes_a_step_redo():
    """σmax(X_j) <= 1.5 σmin(X_j) judged per element, as the certificate σmax/σmin <= k(1 + tol) is: an element
    1e-5 the size of the others with ratio 1.6 breaks it by (1.6 - 1.5)/1.6 relative by numpy SVD, though its
    absolute violation (1e-6) is under 2e-5 · max(1, σmax), the scale the check used before."""
    from singval.lowering import Rewriter

    X = cp.Variable((2, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum(sv.sigma_max(X))), [sv.sigma_max(X) <= 1.5 * sv.sigma_min(X)])
    rw = Rewriter(prob, anchor_mode="constant")
    X.value = np.stack([np.eye(3), 1e-5 * np.diag([1.4, 1.0, 1.0])])
    assert first_order.sigma_bound_violation(prob, rw) is None  # ratio 1.4 <= 1.5
    X.value = np.stack([np.eye(3), 1e-5 * np.diag([1.6, 1.0, 1.0])])
    s = np.linalg.svd(X.value[1], compute_uv=False)
    assert first_order.FIRST_ORDER_ACCEPT_RTOL > 1e-5 * (1.6 - 1.5)  # the old, absolute check let it through
    assert first_order.sigma_bound_violation(prob, rw) == pytest.approx((s[0] - 1.5 * s[-1]) / s[0])
