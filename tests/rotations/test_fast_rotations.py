"""The parallel polar rotations of large 3×3 stacks (linalg3.rotations3) against numpy's SVD."""

from __future__ import annotations

import numpy as np
import pytest

from singval import linalg3
from singval.rotations import project_to_rotations

pytestmark = pytest.mark.skipif(not linalg3.AVAILABLE, reason="numba not installed")


def numpy_rotations(A: np.ndarray) -> np.ndarray:
    """The det-corrected polar rotation written out: U diag(1, 1, det UVᵀ) Vᵀ."""
    U, _, Vt = np.linalg.svd(A)
    U[..., :, -1] *= np.sign(np.linalg.det(U @ Vt))[..., None]
    return U @ Vt


def stack(m: int, seed: int) -> np.ndarray:
    """Rotation · diag(σ) · rotation with σ1/σ3 up to 10³, a fifth of them inverted, some near-isotropic."""
    rng = np.random.default_rng(seed)
    Q1 = numpy_rotations(rng.standard_normal((m, 3, 3)))
    Q2 = numpy_rotations(rng.standard_normal((m, 3, 3)))
    s = np.exp(rng.uniform(np.log(1e-3), 0.0, (m, 3))) * np.exp(rng.uniform(-3, 3, (m, 1)))
    s[: m // 10] = 1.0 + 1e-9 * rng.standard_normal((m // 10, 3))  # near rotations: σ's nearly equal
    s[m // 10: m // 5, 1:] = s[m // 10: m // 5, :1]  # two equal σ's
    s[-(m // 5):, 2] *= -1.0  # inverted elements
    return np.einsum("mij,mj,mjk->mik", Q1, s, Q2)


def test_parallel_rotations_match_numpy():
    A = stack(linalg3.PARALLEL_MIN_ELEMENTS + 11, 0)
    R = linalg3.rotations3(A)
    assert R is not None
    np.testing.assert_allclose(R, numpy_rotations(A), rtol=0, atol=1e-9)
    err = np.abs(R - numpy_rotations(A)).max(axis=(1, 2))
    assert np.median(err) < 1e-13
    np.testing.assert_allclose(np.swapaxes(R, 1, 2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)


def test_degenerate_elements_are_numpys():
    A = stack(linalg3.PARALLEL_MIN_ELEMENTS, 1)
    A[0] = 0.0
    A[1] = np.outer([1.0, 2.0, 3.0], [0.5, -1.0, 2.0])  # rank 1
    A[2] = np.diag([1.0, 1e-7, 1e-7])  # σ2/σ1 below MIN_SIGMA_RATIO
    R = linalg3.rotations3(A)
    assert R is not None
    np.testing.assert_array_equal(R[:3], numpy_rotations(A[:3]))
    np.testing.assert_allclose(np.linalg.det(R[:3]), 1.0, atol=1e-14)


def test_project_to_rotations_takes_it_for_large_stacks_only():
    small = stack(50, 2)
    assert linalg3.rotations3(small) is None
    np.testing.assert_array_equal(project_to_rotations(small), numpy_rotations(small))
    big = stack(linalg3.PARALLEL_MIN_ELEMENTS, 3)
    np.testing.assert_array_equal(project_to_rotations(big), linalg3.rotations3(big))
