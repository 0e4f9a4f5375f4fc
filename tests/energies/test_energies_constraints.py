"""Energies and constraints on simplicial maps against closed forms and numpy."""

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.constraints import bcd, bi, bsi, eqc, positions
from singval.energies import aaap, arap, dirichlet, l1cm, lscm
from singval.errors import BoundError, ShapeError
from singval.maps import SimplicialMap
from singval.mesh import bar, element_differentials, element_volumes, face_adjacency, square


@pytest.fixture
def small_bar():
    V, T = bar(4, 3, 3)
    rng = np.random.default_rng(0)
    V = V + 0.05 * rng.standard_normal(V.shape)  # irregular tets
    return V, T


def test_dirichlet_of_affine_map_is_frobenius_norm(small_bar):
    V, T = small_bar
    M = np.array([[1.2, 0.3, 0.0], [-0.1, 0.8, 0.4], [0.2, 0.0, 1.5]])
    fmap = SimplicialMap(V, T, U0=V @ M.T + [1.0, 2.0, 3.0])
    assert dirichlet(fmap).value == pytest.approx(np.sum(M**2), rel=1e-10)
    assert SimplicialMap(V, T).volumes.sum() == pytest.approx(1.0)


def test_arap_zero_for_rigid_and_closed_form_for_scaled_rotation(small_bar):
    V, T = small_bar
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec([0.3, -0.5, 0.9]).as_matrix()
    fmap = SimplicialMap(V, T, U0=V @ R.T)  # anchors = polar rotations = R
    assert arap(fmap).value == pytest.approx(0.0, abs=1e-10)
    s = 1.7
    fmap.set(V @ (s * R).T)
    assert arap(fmap).value == pytest.approx(3 * (s - 1) ** 2, rel=1e-9)


def test_aaap_matches_independent_sum_over_adjacent_pairs(small_bar):
    V, T = small_bar
    rng = np.random.default_rng(1)
    U = V + 0.3 * rng.standard_normal(V.shape)
    fmap = SimplicialMap(V, T, U0=U)
    A = element_differentials(V, T, U)
    w = element_volumes(V, T)
    ref = sum((w[i] + w[j]) * np.sum((A[i] - A[j]) ** 2) for i, j in face_adjacency(T))
    assert aaap(fmap).value == pytest.approx(ref, rel=1e-9)
    fmap.set(V @ np.diag([1.0, 2.0, 0.5]).T)  # affine: all differentials equal
    assert aaap(fmap).value == pytest.approx(0.0, abs=1e-10)


def test_lscm_and_l1cm_are_weighted_singular_value_gaps(small_bar):
    V, T = small_bar
    rng = np.random.default_rng(2)
    U = V + 0.1 * rng.standard_normal(V.shape)
    fmap = SimplicialMap(V, T, U0=U)  # anchors at the polar rotations -> exact sigma_min
    s = np.linalg.svd(element_differentials(V, T, U), compute_uv=False)
    w = element_volumes(V, T)
    assert lscm(fmap).value == pytest.approx(np.sum(w * (s[:, 0] - s[:, -1]) ** 2), rel=1e-9)
    assert l1cm(fmap).value == pytest.approx(np.sum(w * (s[:, 0] - s[:, -1])), rel=1e-9)


def bend_handles(V):
    """One end fixed, the other shifted sideways by 1.5: unconstrained ARAP reaches distortion 1.38."""
    lo = np.flatnonzero(V[:, 0] == V[:, 0].min())
    hi = np.flatnonzero(V[:, 0] == V[:, 0].max())
    return np.concatenate([lo, hi]), np.concatenate([V[lo], V[hi] + [0.0, 1.5, 0.0]])


@pytest.mark.parametrize("kind,k", [("bcd", 1.3), ("bi", 1.2), ("bsi", 1.2)])
def test_bounded_constraints_are_certified_and_active(kind, k):
    V, T = bar(5, 2, 2)
    idx, tgt = bend_handles(V)
    fmap = SimplicialMap(V, T)
    if kind == "bcd":
        cons = bcd(fmap, k)
    elif kind == "bi":
        cons = bi(fmap, k)
    else:
        scale = bsi(fmap, k)
        cons = scale.constraints
    prob = cp.Problem(cp.Minimize(arap(fmap)), cons + positions(fmap, idx, tgt))
    res = sv.solve(prob, solver="CLARABEL", max_iters=100)
    A = fmap.differentials()
    s = np.linalg.svd(A, compute_uv=False)
    assert np.all(np.linalg.det(A) > 0)
    np.testing.assert_allclose(fmap.U[idx], tgt, atol=1e-6)
    if kind == "bcd":
        assert res.phase1_slack is not None  # identity anchors exclude every bcd(1.3) map here
        assert np.max(s[:, 0] / s[:, -1]) <= k * (1 + 1e-6)
        assert np.max(s[:, 0] / s[:, -1]) >= k * (1 - 1e-3)  # active: unconstrained ARAP reaches 1.38
    elif kind == "bi":
        assert s[:, 0].max() <= k * (1 + 1e-6) and s[:, -1].min() >= (1 - 1e-6) / k
        assert s[:, 0].max() >= k * (1 - 1e-3)
    else:
        sc = float(scale.s.value)
        assert s[:, 0].max() <= sc * k * (1 + 1e-6) and s[:, -1].min() >= sc / k * (1 - 1e-6)
        assert np.max(s[:, 0] / s[:, -1]) <= k * k * (1 + 1e-6)


def test_eqc_tau_certifies_distortion_below_k():
    V, T = square(4)
    corners = np.flatnonzero(np.all((V.min(0) == V) | (V.max(0) == V), axis=1))
    rng = np.random.default_rng(3)
    tgt = V[corners] + 0.3 * rng.standard_normal((4, 2))
    fmap = SimplicialMap(V, T)
    problem = eqc(fmap, k0=5.0)
    prob = cp.Problem(problem.objective, problem.constraints + positions(fmap, corners, tgt)
                      + [dirichlet(fmap) <= 20.0])
    sv.solve(prob, solver="CLARABEL")
    tau = float(problem.tau.value)
    s = np.linalg.svd(fmap.differentials(), compute_uv=False)
    if tau < 0:
        assert np.max(s[:, 0] / s[:, -1]) < 5.0
    assert np.all(s[:, 0] <= 5.0 * s[:, -1] + tau + 1e-6)


def test_bad_bounds_and_shapes():
    V, T = bar(3, 2, 2)
    fmap = SimplicialMap(V, T)
    for fn in (bcd, bi, bsi):
        with pytest.raises(BoundError):
            fn(fmap, 0.5)
    with pytest.raises(BoundError):
        bcd(fmap, float("nan"))
    with pytest.raises(ShapeError):
        fmap.set(np.zeros((3, 3)))
