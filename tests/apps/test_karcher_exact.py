"""Exact Karcher means (n_links=None): extrapolated discrete means against a Riemannian mean computed here."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from singval.apps import rotations as rot
from singval.apps.rotations.karcher_exact import extrapolation_weights
from singval.errors import ParameterValueError


def log(R):
    """Log map of SO(3) (rotation vectors), written out: angle from the trace, axis from the skew part."""
    R = np.asarray(R)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    theta = np.arccos(cos)
    skew = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    sin = np.sin(theta)
    factor = np.where(theta > 1e-8, theta / (2 * np.where(sin > 1e-300, sin, 1.0)), 0.5)
    return factor[..., None] * skew


def exp(v):
    """Exp map of SO(3) (Rodrigues' formula)."""
    theta = np.linalg.norm(v)
    if theta < 1e-15:
        return np.eye(3)
    k = v / theta
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


def angle_deg(A, B):
    return float(np.degrees(np.linalg.norm(log(A.T @ B))))


def riemannian_mean(R, w):
    """Karcher mean by Riemannian gradient descent: M <- M exp(Σ w_j log(Mᵀ R_j)) to a zero gradient."""
    M = R[int(np.argmax(w))]
    for _ in range(500):
        step = np.tensordot(w, log(np.swapaxes(M, -1, -2)[None] @ R), axes=1)
        M = M @ exp(step)
        if np.linalg.norm(step) < 1e-14:
            break
    return M


def spread_set(spread_deg, seed, k=4):
    """k rotations at angles in [spread/2, spread] from a random centre, random axes and weights."""
    rng = np.random.default_rng(seed)
    centre = Rotation.random(random_state=rng).as_matrix()
    out = []
    for _ in range(k):
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        out.append(centre @ exp(np.radians(rng.uniform(spread_deg / 2, spread_deg)) * axis))
    return np.stack(out), rng.dirichlet(np.ones(k))


@pytest.mark.parametrize("spread", [20.0, 45.0, 90.0])
def test_exact_mode_is_the_riemannian_mean(spread):
    for seed in range(2):
        R, w = spread_set(spread, seed)
        ref = riemannian_mean(R, w)
        sol = rot.karcher_mean(R, w, return_result=True)  # n_links=None: the default
        assert angle_deg(sol.mean, ref) <= 1e-3
        assert sol.levels[0] == 1 and sol.levels == list(range(1, sol.n_links + 1))
        assert sol.change_deg < 1e-3
        # the finest level alone (the paper's method at that n) is much further off
        assert angle_deg(sol.level_means[-1], ref) > 10 * angle_deg(sol.mean, ref)
        if spread == 90.0:  # where the paper's 5 links are visibly off the Karcher mean
            assert angle_deg(rot.karcher_mean(R, w, n_links=5), ref) > 0.01


def test_two_rotation_exact_mean_is_slerp():
    """The Karcher mean of two rotations with weights (1 − u, u) is SLERP at u."""
    A, B = Rotation.from_rotvec([[0.3, -0.2, 0.1], [1.4, 0.9, -0.5]]).as_matrix()
    for u in (0.25, 0.7):
        m = rot.karcher_mean(np.stack([A, B]), [1 - u, u])
        expected = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([A, B])))([u]).as_matrix()[0]
        assert angle_deg(m, expected) <= 1e-3


def test_explore_exact_borders_are_slerp():
    C = Rotation.from_euler("xyz", [[0, 0, 0], [0, 0, 80], [70, 0, 0], [60, 10, 70]], degrees=True).as_matrix()
    res = rot.explore(C, (3, 4), n_links=None, return_result=True)
    # the border cells are two-rotation means: at SLERP(u) itself, not only on the curve (n_links=5 is 0.1° off)
    assert res.max_border("ours", "slerp") <= 1e-3
    paper = rot.explore(C, (3, 4), n_links=5, return_result=True)
    assert paper.max_border("ours", "slerp") > 0.01


def test_extrapolation_weights_reproduce_polynomials_in_one_over_n_squared():
    levels = [1, 2, 3, 4]
    L = extrapolation_weights(levels)
    h = 1.0 / np.asarray(levels, float) ** 2
    for coeffs in ([2.0], [1.0, -3.0], [0.5, 2.0, -1.0, 4.0]):
        values = np.polyval(coeffs[::-1], h)
        assert L @ values == pytest.approx(coeffs[0], abs=1e-12)


def test_bad_tolerance_is_a_clear_error():
    R, w = spread_set(30.0, 0)
    with pytest.raises(ParameterValueError, match="tol_deg"):
        rot.karcher_mean(R, w, tol_deg=0.0)
