import numpy as np
import pytest

from singval.errors import BoundError, ShapeError
from singval.metrics import certify


def test_certify_diagonal_closed_form():
    A = np.stack([np.diag([3.0, 2.0, 1.0]), np.diag([1.0, 1.0, -0.5])])
    c = certify(A, sigma_max=2.5, sigma_min=0.75, distortion=2.0, orientation=True)
    np.testing.assert_allclose(c.sigma_max, [3.0, 1.0])
    np.testing.assert_allclose(c.sigma_min, [1.0, 0.5])
    np.testing.assert_allclose(c.distortion, [3.0, 2.0])
    assert c.flips == 1
    assert c.violations["sigma_max"] == pytest.approx(3.0 / 2.5 - 1)
    assert c.violations["sigma_min"] == pytest.approx(1 - 0.5 / 0.75)
    assert c.violations["distortion"] == pytest.approx(0.5)
    assert not c.ok


def test_certify_within_tolerance_is_ok_and_random_matches_svd():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((30, 3, 3))
    s = np.linalg.svd(A, compute_uv=False)
    c = certify(A, sigma_max=s[:, 0].max() * (1 + 1e-6), rtol=1e-5)
    assert c.ok and c.summary()["max_sigma_max"] == pytest.approx(s[:, 0].max())
    assert c.flips == int(np.sum(np.linalg.det(A) < 0))


def test_certify_bad_input():
    with pytest.raises(ShapeError):
        certify(np.ones((3, 2)))
    with pytest.raises(ShapeError):
        certify(np.full((2, 2), np.nan))
    with pytest.raises(BoundError):
        certify(np.eye(3), sigma_max=-1)
    with pytest.raises(BoundError):
        certify(np.eye(3), distortion=0.5)
