"""Stepping back from an inaccurate step that breaks the bounds, judged per element (the frog-lung bug).

On frog-lung (16k tets, ``--max-iters 1``) the only f_our ADMM step came back ``optimal_inaccurate`` at
distortion 20.54 > k = 20 on crushed tets (σ ~ 1e-3 of the median); the loop measured the violation
``σmax - k σmin`` against ``1e-4 · max σmax`` over the whole map, which the crushed tets never reach, and kept
the step instead of going back to f_init's point. Here the same thing on a stack of matrices of mixed scale.
"""

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.apps.deformation import deform
from singval.mesh import bar, element_differentials
from singval.solvers.cvxpy_backend import CvxpySession
from singval.solvers.direct import DirectSession

K = 2.0
#: three crushed elements among large ones, as on the lung's map
SCALES = np.array([1e-3, 1e-3, 1e-3, 10.0, 10.0, 1.0])


def _stretch(ratio):
    return np.diag([ratio, 1.0, 1.0])


def _ratios(X):
    s = np.linalg.svd(X, compute_uv=False)
    return s[:, 0] / s[:, -1]


def mixed_scale_problem(start_ratio):
    """``min Σ ||X_j - T_j||²`` s.t. ``σmax(X_j) <= K σmin(X_j)``; targets at ratio 3, start at ``start_ratio``."""
    T = SCALES[:, None, None] * _stretch(3.0)
    X = cp.Variable((len(SCALES), 3, 3), value=SCALES[:, None, None] * _stretch(start_ratio))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_max(X) <= K * sv.sigma_min(X)])
    return prob, X


def flaky_first_solve(monkeypatch, perturb):
    """The first main solve returns its point through ``perturb`` and calls it ``optimal_inaccurate``."""
    calls = []

    def wrap(real):
        def solve(self, phase1=False):
            info = real(self, phase1)
            calls.append(info.status)
            if len(calls) == 1 and not phase1:
                for v in self.rewriter.problem.variables():
                    v.value = perturb(np.array(v.value))
                info.status = "optimal_inaccurate"  # as the ADMM at its iteration cap
            return info
        return solve

    for cls in (CvxpySession, DirectSession):  # small problems go through DirectSession
        monkeypatch.setattr(cls, "solve", wrap(cls.solve))
    return calls


def break_crushed_element(X):
    """The solved point with element 0 (σ = 1e-3) pushed to ratio K · 1.027 (the lung's 2.7 %)."""
    X[0] = SCALES[0] * _stretch(K * 1.027)
    return X


def test_a_capped_run_whose_only_step_breaks_the_bound_returns_the_start(monkeypatch):
    prob, X = mixed_scale_problem(start_ratio=1.5)
    start = np.array(X.value)
    calls = flaky_first_solve(monkeypatch, break_crushed_element)
    res = sv.solve(prob, solver="CLARABEL", max_iters=1, tol=0.0)
    # the broken element's absolute violation, 1e-3 (2.054 - 2) = 5.4e-5, is below 1e-4 · max σmax = 3e-3:
    # the old global scale accepted this step
    assert len(calls) == 1
    assert res.status == "stalled" and "went back to the start" in res.message
    assert _ratios(X.value).max() <= K * (1 + 1e-4)  # numpy SVD of the returned point
    np.testing.assert_allclose(X.value, start)


def test_a_later_broken_step_goes_back_to_the_last_certified_iterate(monkeypatch):
    """Two steps: the first accepted (it meets the bound), the second broken: back to the first, named."""
    prob, X = mixed_scale_problem(start_ratio=1.5)
    calls = []

    def wrap(real):
        def solve(self, phase1=False):
            info = real(self, phase1)
            calls.append(np.array(X.value))
            if len(calls) == 2:
                X.value = break_crushed_element(np.array(X.value))
                info.status = "optimal_inaccurate"
            return info
        return solve

    for cls in (CvxpySession, DirectSession):
        monkeypatch.setattr(cls, "solve", wrap(cls.solve))
    res = sv.solve(prob, solver="CLARABEL", max_iters=5, tol=0.0)
    assert res.status == "stalled" and "went back to iteration 0" in res.message
    assert _ratios(X.value).max() <= K * (1 + 1e-4)
    np.testing.assert_allclose(X.value, calls[0], atol=1e-12)


def test_with_no_point_that_met_the_bound_the_step_is_kept_and_said(monkeypatch, caplog):
    prob, X = mixed_scale_problem(start_ratio=2.5)  # the start breaks the bound too
    flaky_first_solve(monkeypatch, break_crushed_element)
    res = sv.solve(prob, solver="CLARABEL", max_iters=1, tol=0.0, phase1="never")
    assert "no earlier point met them" in res.message and "kept" in res.message
    assert "the last iterate that met them" not in res.message
    assert _ratios(X.value).max() == pytest.approx(K * 1.027)  # the broken point, not a silent repair
    assert not sv.certify(X.value, sigma_max=None, sigma_min=None, distortion=K).ok


def test_the_app_is_loud_when_no_point_met_the_bound(monkeypatch):
    """deform from a start that breaks bcd, whose only step is broken: status bound_violated (checked by SVD)."""
    V, T = bar(3, 2, 2)
    k = 1.5
    U0 = V * [1.0, 1.0, 2.0]  # every tet at distortion 2 > k
    fixed = np.flatnonzero(V[:, 0] == V[:, 0].min())

    def shear_far_end(x):
        U = x.reshape(V.shape).copy()  # SimplicialMap's variable: positions, row-major (n*3,)
        U[V[:, 0] == V[:, 0].max(), 1] += 5.0
        return U.ravel()

    flaky_first_solve(monkeypatch, shear_far_end)
    from singval.apps.handles import Handle

    res = deform(V, T, [Handle(fixed, V[fixed], "fixed")], energy="arap", constraint="bcd", k=k, init=U0,
                 solver="CLARABEL", max_iters=1, phase1="never")
    A = element_differentials(V, T, res.U)
    assert _ratios(A).max() > k * (1 + 1e-4)
    assert res.status == "bound_violated"
