"""SDPA and CVXOPT (the gpl-solvers extra) through CVXPY: probed, and solving singval's problems like Clarabel."""

import warnings

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.apps.deformation import deform
from singval.apps.handles import Handle, select_vertices
from singval.mesh import bar
from singval.solvers import usable_solvers
from singval.solvers.cvxpy_backend import CvxpyBackend, full_matrix_psd, per_matrix_psd

NEW = ["SDPA", "CVXOPT"]


def _need(name):
    if name not in cp.installed_solvers():
        pytest.skip(f"{name} not installed (pip install -e '.[gpl-solvers]'; make test installs it)")


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SDPA's 'Solution may be inaccurate', eigs fallbacks
        yield


@pytest.mark.parametrize("name", NEW)
def test_new_solver_solves_the_probe_sdp(name):
    _need(name)
    assert CvxpyBackend(name).probe() is None
    assert name in usable_solvers()


def test_full_matrix_solvers_get_one_symmetric_lmi_per_matrix():
    """A non-symmetric PSD argument and a batched stack, the two shapes singval's LMIs have."""
    _need("CVXOPT")
    assert full_matrix_psd("CVXOPT") and full_matrix_psd("SDPA") and not full_matrix_psd("SCS")
    X = cp.Variable((2, 2))
    prob = cp.Problem(cp.Minimize(cp.trace(X)), [X >> 0, X[0, 1] == 1, X[1, 0] == -1, cp.diag(X) <= 5])
    # the symmetric part diag(X) is PSD iff diag(X) >= 0: the minimum is 0 (the lower triangle's completion gives 2)
    assert per_matrix_psd(prob).solve(solver="CVXOPT") == pytest.approx(0.0, abs=1e-6)
    Y = cp.Variable((2, 3, 3))
    T = np.stack([np.diag([3.0, 2.0, 0.1])] * 2)
    p2 = cp.Problem(cp.Minimize(cp.sum_squares(Y - T)), [sv.sigma_max(Y) <= 1.5, sv.sigma_min(Y) >= 0.5])
    res = sv.solve(p2, solver="CVXOPT")
    # closed form: each singular value clipped to [0.5, 1.5] -> (3-1.5)² + (2-1.5)² + (0.5-0.1)², twice
    assert res.objective == pytest.approx(2 * (1.5**2 + 0.5**2 + 0.4**2), rel=1e-6)


def _bend(V):
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)))
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)))
    return [Handle(lo, V[lo]), Handle(hi, V[hi] + [0.0, 1.5, 0.0])]


@pytest.mark.parametrize("name", NEW)
def test_new_solver_certifies_a_bcd_bar_like_clarabel(name):
    _need(name)
    V, T = bar(5, 2, 2)
    k = 1.3
    runs = {s: deform(V, T, _bend(V), energy="arap", constraint="bcd", k=k, init="aaap", solver=s, max_iters=15)
            for s in ("CLARABEL", name)}
    ref, ours = runs["CLARABEL"], runs[name]
    assert ours.status == "certified"
    assert ours.objective == pytest.approx(ref.objective, rel=1e-4)
    # distortion by numpy SVD of the returned map's Jacobians
    U = np.asarray(ours.U)
    E = V[T[:, 1:]] - V[T[:, :1]]
    F = U[T[:, 1:]] - U[T[:, :1]]
    J = np.swapaxes(F, 1, 2) @ np.linalg.inv(np.swapaxes(E, 1, 2))
    s = np.linalg.svd(J, compute_uv=False)
    assert (s[:, 0] / s[:, -1]).max() <= k * (1 + 1e-4) and np.all(np.linalg.det(J) > 0)
