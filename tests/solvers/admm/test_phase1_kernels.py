"""The compiled slack step of the ADMM phase-I against CVXPY and against the numpy reference, every branch."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import singval as sv
from singval.solvers.admm import phase1_kernels
from singval.solvers.admm.phase1 import prox_slack_min

pytestmark = pytest.mark.skipif(not phase1_kernels.AVAILABLE, reason="numba not installed")


def _cases(m, seed):
    rng = np.random.default_rng(seed)
    Y = rng.standard_normal((m, 3, 3))
    R = Rotation.random(m, random_state=seed).as_matrix()
    tau = rng.uniform(-0.5, 2.0, m)
    c = rng.uniform(0.0, 2.0, m)
    return Y, tau, R, c


@pytest.mark.parametrize("fixed", [False, True])
def test_kernel_matches_cvxpy(fixed):
    Y, tau, R, c = _cases(4, seed=7)
    Z, T, xi = phase1_kernels.prox_slack_min3(Y, tau, R, c, fixed_s=fixed)
    for j in range(len(Y)):
        Zc = cp.Variable((3, 3))
        xic = cp.Variable(nonneg=True)
        Tc = tau[j] if fixed else cp.Variable()
        obj = c[j] * xic + 0.5 * cp.sum_squares(Zc - Y[j]) + (0 if fixed else 0.5 * cp.square(Tc - tau[j]))
        cp.Problem(cp.Minimize(obj), [sv.sigma_min(Zc, anchor=R[j]) >= Tc - xic]).solve(
            solver="CLARABEL", tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
        np.testing.assert_allclose(Z[j], Zc.value, atol=2e-5)
        assert T[j] == pytest.approx(float(tau[j] if fixed else Tc.value), abs=2e-5)
        assert xi[j] == pytest.approx(float(xic.value), abs=2e-5)


@pytest.mark.parametrize("fixed", [False, True])
def test_kernel_matches_the_numpy_reference_on_every_branch(fixed):
    Y, tau, R, c = _cases(3000, seed=3)
    Y[:300] = R[:300] * 5.0  # sym(Rᵀ Y) = 5 I > τ: feasible, returned untouched
    Zr, Tr, xir = prox_slack_min(Y, tau, R, c, fixed_s=fixed)
    Z, T, xi = phase1_kernels.prox_slack_min3(Y, tau, R, c, fixed_s=fixed)
    np.testing.assert_allclose(Z, Zr, atol=1e-10)
    np.testing.assert_allclose(T, Tr, atol=1e-10)
    np.testing.assert_allclose(xi, xir, atol=1e-10)
    np.testing.assert_array_equal(Z[:300], Y[:300])
    moved = np.any(Z != Y, axis=(1, 2))
    assert np.sum(xi > 0) > 100 and np.sum(moved & (xi == 0)) > 100  # slack paid / plain projection
    B = np.swapaxes(R, 1, 2) @ Z  # every returned point is in the set (eigvalsh, independent of both)
    assert np.all(np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, 1, 2)))[:, 0] >= T - xi - 1e-9)
