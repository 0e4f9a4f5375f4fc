import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from singval.errors import ParameterValueError, ShapeError
from singval.rotations import geodesic_angle, is_rotation, polar, project_to_rotations


def test_polar_matches_scipy_for_positive_det():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((50, 3, 3))
    A[np.linalg.det(A) < 0, :, 0] *= -1
    R, S = polar(A)
    for a, r, s in zip(A, R, S, strict=True):
        r_ref, s_ref = scipy.linalg.polar(a)
        np.testing.assert_allclose(r, r_ref, atol=1e-10)
        np.testing.assert_allclose(s, s_ref, atol=1e-10)


def test_polar_det_corrected_for_negative_det():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((40, 3, 3))
    A[np.linalg.det(A) > 0, :, 0] *= -1
    R, S = polar(A)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R @ S, A, atol=1e-10)
    np.testing.assert_allclose(S, np.swapaxes(S, 1, 2), atol=1e-12)
    # S's smallest eigenvalue is -sigma_min(A)
    lam = np.linalg.eigvalsh(S)[:, 0]
    np.testing.assert_allclose(lam, -np.linalg.svd(A, compute_uv=False)[:, -1], atol=1e-10)


def test_projection_is_the_closest_rotation():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((3, 3))
    R = project_to_rotations(A)
    assert is_rotation(R)
    others = Rotation.random(2000, random_state=3).as_matrix()
    assert np.linalg.norm(A - R) <= np.linalg.norm(A - others, axis=(1, 2)).min() + 1e-12


def test_geodesic_angle_matches_scipy():
    r1 = Rotation.random(100, random_state=4)
    r2 = Rotation.random(100, random_state=5)
    ang = geodesic_angle(r1.as_matrix(), r2.as_matrix())
    np.testing.assert_allclose(ang, (r1.inv() * r2).magnitude(), atol=1e-9)
    assert geodesic_angle(np.eye(3), np.eye(3)) == pytest.approx(0.0, abs=1e-15)


def test_2d_angle_and_bad_shape():
    t = 0.7
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    assert geodesic_angle(np.eye(2), R) == pytest.approx(t)
    with pytest.raises(ShapeError):
        polar(np.ones((3, 2)))


def test_polar_refuses_non_finite_input():
    A = np.eye(3)
    A[1, 2] = np.nan
    with pytest.raises(ParameterValueError, match=r"NaN or inf \(first at index \(1, 2\)\)"):
        polar(A)
    with pytest.raises(ParameterValueError, match=r"first at index \(1, 0, 0\)"):
        project_to_rotations(np.stack([np.eye(3), np.full((3, 3), np.inf)]))
