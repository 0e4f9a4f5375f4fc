"""The ADMM's inner bound check with the numba singular values gives numpy's answer (svals.py)."""

from __future__ import annotations

import numpy as np
import pytest

from singval.solvers.admm import kernels, svals
from singval.solvers.admm.scalars import bound_violation

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed")


def _numpy_violation(kind: str, A: np.ndarray, k: float) -> float:
    """The check written out with numpy's SVD and det (the reference)."""
    s = np.linalg.svd(A, compute_uv=False)
    if np.any(np.linalg.det(A) <= 0):
        return np.inf
    if kind == "bcd":
        return float(np.max(s[:, 0] / s[:, 2]) / k - 1.0)
    if kind == "bi":
        return float(max(s[:, 0].max() / k - 1.0, 1.0 - s[:, 2].min() * k))
    return float(np.sqrt(s[:, 0].max() / s[:, 2].min()) / k - 1.0)


def _stack(m: int, seed: int, spread: float = 0.3) -> np.ndarray:
    """(m, 3, 3) rotations times diagonal stretches in [1 - spread, 1 + spread], times rotations."""
    rng = np.random.default_rng(seed)
    Q1, _ = np.linalg.qr(rng.standard_normal((m, 3, 3)))
    Q2, _ = np.linalg.qr(rng.standard_normal((m, 3, 3)))
    Q1 *= np.sign(np.linalg.det(Q1))[:, None, None]
    Q2 *= np.sign(np.linalg.det(Q2))[:, None, None]
    d = rng.uniform(1 - spread, 1 + spread, (m, 3))
    return np.einsum("mij,mj,mjk->mik", Q1, d, Q2)


def test_fast_values_match_numpy_to_rounding():
    A = _stack(2000, 0) * np.random.default_rng(1).uniform(0.1, 10.0, (2000, 1, 1))
    s, det = svals.fast_svals_det3(A)
    s_ref = np.linalg.svd(A, compute_uv=False)
    scale = s_ref[:, :1]
    assert np.max(np.abs(s - s_ref) / scale) < 1e-12
    assert np.max(np.abs(det - np.linalg.det(A)) / scale[:, 0] ** 3) < 1e-12


@pytest.mark.parametrize("kind", ["bcd", "bi", "bsi"])
def test_check_equals_numpy_on_a_large_stack(kind):
    m = svals.MIN_ELEMENTS + 5000
    A = _stack(m, 2)
    # near-ties at the extremes: two elements 1e-13 apart in their ratio / σmax / σmin
    A[10] = np.diag([1.45, 1.0, 0.6])
    A[11] = np.diag([1.45, 1.0, 0.6 * (1 + 1e-13)])
    k = {"bcd": 2.5, "bi": 1.5, "bsi": 1.6}[kind]
    got = bound_violation(kind, A, k)
    assert got == _numpy_violation(kind, A, k)


def test_a_flip_and_a_near_singular_element_are_numpys():
    m = svals.MIN_ELEMENTS + 100
    A = _stack(m, 3)
    A[7] = np.diag([1.0, 1.0, 1e-14])  # det 1e-14 > 0: not flipped (the cofactor value is re-done by numpy)
    s, det = svals.svals_det("bcd", A)
    assert det[7] == np.linalg.det(A[7]) and det[7] > 0
    assert s[7, 2] == np.linalg.svd(A[7], compute_uv=False)[2]  # the largest ratio: numpy's value
    assert bound_violation("bcd", A, 3.0) == _numpy_violation("bcd", A, 3.0)
    A[9] = np.diag([1.0, 1.0, -0.5])
    assert bound_violation("bcd", A, 3.0) == np.inf == _numpy_violation("bcd", A, 3.0)


def test_below_the_threshold_numpy_is_used():
    A = _stack(50, 4)
    s, det = svals.svals_det("bcd", A)
    assert np.array_equal(s, np.linalg.svd(A, compute_uv=False))
    assert np.array_equal(det, np.linalg.det(A))
