"""The sparse LMI operators of ``singval/atoms/lmi.py`` against dense constructions written here."""

import cvxpy as cp
import numpy as np
import pytest

from singval.atoms.lmi import (
    anchored_product_op,
    scaled_identity_op,
    sigma_max_lmi,
    sigma_max_lmi_ops,
    sigma_min_lmi,
)

CASES = [(1, 2), (4, 2), (1, 3), (5, 3)]


def _dense_sigma_max_blocks(A, t):
    """[[t_j I, A_j], [A_jᵀ, t_j I]] per matrix, by np.block."""
    d = A.shape[-1]
    return np.stack([np.block([[tj * np.eye(d), Aj], [Aj.T, tj * np.eye(d)]]) for Aj, tj in zip(A, t, strict=True)])


@pytest.mark.parametrize("m, d", CASES)
def test_sigma_max_ops_assemble_the_block_matrices_exactly(m, d):
    rng = np.random.default_rng(m * 10 + d)
    A, t = rng.standard_normal((m, d, d)), rng.standard_normal(m)
    P, Q = sigma_max_lmi_ops(m, d)
    assert P.shape == (m * 4 * d * d, m * d * d) and Q.shape == (m * 4 * d * d, m)
    assert P.nnz == 2 * m * d * d and Q.nnz == 2 * d * m  # A and Aᵀ once each; t on the 2d diagonal
    np.testing.assert_array_equal(P @ A.ravel() + Q @ t, _dense_sigma_max_blocks(A, t).ravel())


@pytest.mark.parametrize("m, d", CASES)
def test_scaled_identity_op_is_s_times_identity(m, d):
    s = np.random.default_rng(d).standard_normal(m)
    Q = scaled_identity_op(m, d)
    assert Q.shape == (m * d * d, m)
    np.testing.assert_array_equal(Q @ s, (s[:, None, None] * np.eye(d)).ravel())


@pytest.mark.parametrize("m, d", CASES)
def test_anchored_product_op_is_rt_a(m, d):
    rng = np.random.default_rng(100 + m * d)
    R, A = rng.standard_normal((m, d, d)), rng.standard_normal((m, d, d))  # linear in R: any matrices do
    L = anchored_product_op(R)
    assert L.shape == (m * d * d, m * d * d) and L.nnz == m * d * d * d  # d entries per row
    dense = np.stack([Rj.T @ Aj for Rj, Aj in zip(R, A, strict=True)])
    np.testing.assert_allclose(L @ A.ravel(), dense.ravel(), rtol=0, atol=1e-14)


@pytest.mark.parametrize("m, d", CASES)
def test_sigma_max_lmi_constrains_the_dense_blocks(m, d):
    rng = np.random.default_rng(7 + m)
    A, t = cp.Variable((m, d, d)), cp.Variable(m)
    A.value, t.value = rng.standard_normal((m, d, d)), rng.standard_normal(m)
    con = sigma_max_lmi(A, t)
    assert con.args[0].shape == (m, 2 * d, 2 * d)
    np.testing.assert_allclose(con.args[0].value, _dense_sigma_max_blocks(A.value, t.value), atol=1e-14)


def test_sigma_max_lmi_of_one_matrix_and_its_meaning():
    """(d, d) and scalar t: one (2d, 2d) block, PSD exactly when t >= σmax (eigenvalues t ± σ_i)."""
    rng = np.random.default_rng(3)
    Av = rng.standard_normal((3, 3))
    smax = np.linalg.svd(Av, compute_uv=False)[0]
    A, t = cp.Variable((3, 3)), cp.Variable()
    con = sigma_max_lmi(A, t)
    A.value = Av
    for tv, psd in ((smax * (1 + 1e-9), True), (smax * 0.999, False)):
        t.value = tv
        block = con.args[0].value
        np.testing.assert_allclose(block, _dense_sigma_max_blocks(Av[None], [tv])[0], atol=1e-14)
        assert bool(np.linalg.eigvalsh(block).min() >= -1e-12) is psd


@pytest.mark.parametrize("m, d", CASES)
def test_sigma_min_lmi_is_rt_a_minus_s_identity(m, d):
    rng = np.random.default_rng(50 + m * d)
    Av, sv_, R = rng.standard_normal((m, d, d)), rng.standard_normal(m), rng.standard_normal((m, d, d))
    dense = np.stack([Rj.T @ Aj - sj * np.eye(d) for Rj, Aj, sj in zip(R, Av, sv_, strict=True)])
    A, s = cp.Variable((m, d, d)), cp.Variable(m)
    A.value, s.value = Av, sv_
    constant = sigma_min_lmi(A, s, R)  # R baked into a sparse operator
    param = cp.Parameter((m, d, d), value=R)
    symbolic = sigma_min_lmi(A, s, param)  # R stays a Parameter (DPP path)
    for con in (constant, symbolic):
        assert con.args[0].shape == (m, d, d)
        np.testing.assert_allclose(con.args[0].value, dense, atol=1e-13)
