"""Atoms against closed forms and SVD: values, projections, canonicalisation."""

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.atoms import Anchor, anchored_minorant
from singval.errors import BoundError, ParameterValueError, ShapeError, SolverError


def closed_form_2x2(A):
    """σmax, σmin of a 2×2 matrix from its similarity / anti-similarity parts."""
    a, b, c, d = A[..., 0, 0], A[..., 0, 1], A[..., 1, 0], A[..., 1, 1]
    sim = np.hypot((a + d) / 2, (c - b) / 2)
    anti = np.hypot((a - d) / 2, (b + c) / 2)
    return sim + anti, np.abs(sim - anti)


def test_sigma_max_value_matches_closed_form_2x2():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((25, 2, 2))
    smax, smin = closed_form_2x2(A)
    np.testing.assert_allclose(sv.sigma_max(cp.Constant(A)).value, smax, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.svd(A, compute_uv=False)[:, -1], smin, rtol=1e-10)
    assert sv.sigma_max(cp.Constant(A[0])).shape == ()
    assert sv.sigma_max(cp.Constant(A)).shape == (25,)


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_maximize_sigma_min_on_a_segment_matches_closed_form(solver):
    """max σmin(X) over X = (1-θ) P + θ Q, θ ∈ [0, 1]: the loop vs a grid of the closed form."""
    def rot(t):
        return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    P = rot(0.4) @ np.diag([2.0, 0.3])
    Q = rot(1.1) @ np.diag([0.5, 1.6])
    theta = cp.Variable()
    X = (1 - theta) * P + theta * Q
    prob = cp.Problem(cp.Maximize(sv.sigma_min(X)), [theta >= 0, theta <= 1])
    res = sv.solve(prob, solver=solver, tol=1e-9 if solver == "CLARABEL" else 1e-6)
    grid = np.linspace(0, 1, 200001)
    _, smin = closed_form_2x2((1 - grid)[:, None, None] * P + grid[:, None, None] * Q)
    assert res.status == "converged"
    assert res.objective == pytest.approx(smin.max(), abs=1e-4)
    assert float(theta.value) == pytest.approx(grid[smin.argmax()], abs=1e-3)
    assert res.n_iterations <= 30


def test_anchored_minorant_is_a_minorant_tight_at_polar():
    rng = np.random.default_rng(1)
    A = rng.standard_normal((200, 3, 3))
    R = sv.project_to_rotations(rng.standard_normal((200, 3, 3)))
    smin = np.linalg.svd(A, compute_uv=False)[:, -1]
    assert np.all(anchored_minorant(A, R) <= smin + 1e-12)
    Rp, _ = sv.polar(A)
    pos = np.linalg.det(A) > 0
    np.testing.assert_allclose(anchored_minorant(A, Rp)[pos], smin[pos], atol=1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_projection_onto_sigma_max_ball_matches_svd_clamp(seed):
    rng = np.random.default_rng(seed)
    T = rng.standard_normal((12, 3, 3)) * 1.5
    gamma = 1.3
    X = cp.Variable((12, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_max(X) <= gamma])
    res = sv.solve(prob, solver="CLARABEL", preset="high")
    U, s, Vt = np.linalg.svd(T)
    ref = U @ (np.minimum(s, gamma)[..., None] * Vt)
    # the minimiser is accurate to about sqrt(solver gap); the objective to the gap
    np.testing.assert_allclose(X.value, ref, atol=1e-5)
    assert res.objective == pytest.approx(np.sum((ref - T) ** 2), rel=1e-7)
    assert res.n_iterations == 1  # no anchors: one convex solve


@pytest.mark.parametrize("seed", range(4))
def test_projection_onto_sigma_min_set_is_certified_and_matches_clamp(seed):
    rng = np.random.default_rng(10 + seed)
    T = rng.standard_normal((10, 3, 3))
    T[np.linalg.det(T) < 0, :, 0] *= -1  # orientation-preserving targets
    gamma = 0.6
    X = cp.Variable((10, 3, 3))
    R0 = sv.project_to_rotations(T + 0.05 * rng.standard_normal(T.shape))  # a nearby start
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_min(X, anchor=R0) >= gamma])
    res = sv.solve(prob, solver="CLARABEL")
    cert = sv.certify(X.value, sigma_min=gamma, orientation=True)
    assert cert.sigma_min.min() >= gamma - 1e-6
    assert cert.flips == 0
    U, s, Vt = np.linalg.svd(T)
    ref = U @ (np.maximum(s, gamma)[..., None] * Vt)
    assert res.objective == pytest.approx(np.sum((ref - T) ** 2), rel=1e-5, abs=1e-7)


def test_plain_cvxpy_solve_accepts_atoms():
    rng = np.random.default_rng(3)
    T = rng.standard_normal((5, 3, 3))
    X = cp.Variable((5, 3, 3))
    value = cp.Problem(cp.Minimize(cp.sum(sv.sigma_max(X))), [X == T]).solve(solver="CLARABEL")
    assert value == pytest.approx(np.linalg.svd(T, compute_uv=False)[:, 0].sum(), rel=1e-6)
    Y = cp.Variable((3, 3))
    value = cp.Problem(cp.Maximize(sv.sigma_min(Y)), [np.diag([3.0, 2.0, 0.5]) == Y]).solve(solver="SCS")
    assert value == pytest.approx(0.5, abs=1e-4)


def test_sigma_min_in_objective_difference_is_dcp():
    X = cp.Variable((4, 3, 3))
    expr = cp.sum(sv.sigma_max(X) - sv.sigma_min(X))
    assert expr.is_convex()
    assert cp.Problem(cp.Minimize(expr)).is_dcp()
    assert not cp.Problem(cp.Maximize(expr)).is_dcp()


def test_bad_inputs_raise_singval_errors():
    with pytest.raises(ShapeError):
        sv.sigma_max(cp.Variable((3, 2)))
    with pytest.raises(ShapeError):
        sv.sigma_min(cp.Variable(3))
    with pytest.raises(ShapeError):
        sv.sigma_max(cp.Variable((2, 2, 3, 3)))
    with pytest.raises(BoundError):
        _ = sv.sigma_max(cp.Variable((3, 3))) <= -1.0
    with pytest.raises(BoundError):
        _ = sv.sigma_min(cp.Variable((2, 3, 3))) >= np.array([0.5, -0.1])
    with pytest.raises(BoundError):
        _ = sv.sigma_max(cp.Variable((3, 3))) <= float("nan")
    with pytest.raises(ShapeError):
        sv.sigma_min(cp.Variable((2, 3, 3)), anchor=Anchor(shape=(3, 3)))
    with pytest.raises(ParameterValueError):
        Anchor(value=2 * np.eye(3))  # not a rotation
    with pytest.raises(ParameterValueError):
        Anchor(value=np.full((3, 3), np.nan))


def test_nan_values_and_unknown_solver_are_reported():
    X = cp.Variable((3, 3))
    target = np.eye(3)
    target[1, 2] = np.nan
    with pytest.raises(ParameterValueError, match="NaN"):
        sv.solve(cp.Problem(cp.Minimize(cp.sum_squares(X - target)), [sv.sigma_max(X) <= 1]))
    P = cp.Parameter((3, 3))
    with pytest.raises(ValueError):  # CVXPY itself refuses NaN parameter values
        P.value = np.full((3, 3), np.nan)
    with pytest.raises(ParameterValueError, match="no value"):
        sv.solve(cp.Problem(cp.Minimize(cp.sum_squares(X - P)), [sv.sigma_max(X) <= 1]))
    R = Anchor(shape=(3, 3), expr=X)
    with pytest.raises(ParameterValueError, match="NaN"):
        R.value = np.full((3, 3), np.nan)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - 2 * np.eye(3))), [sv.sigma_max(X) <= 1])
    with pytest.raises(SolverError, match="usable here"):
        sv.solve(prob, solver="NO_SUCH_SOLVER")


def test_sigma_max_value_follows_its_argument_after_the_memo():
    """``SigmaMax.numeric`` remembers its last value by content: a changed argument gives the new σmax (numpy SVD),
    and the returned array is a copy (changing it does not change the next read)."""
    import cvxpy as cp
    import numpy as np

    import singval as sv

    rng = np.random.default_rng(3)
    X = cp.Variable((5, 3, 3))
    atom = sv.sigma_max(X)
    for _ in range(3):
        A = rng.normal(size=(5, 3, 3))
        X.value = A
        first = atom.value
        assert np.allclose(first, np.linalg.svd(A, compute_uv=False)[:, 0], rtol=1e-14, atol=0)
        first[:] = -1.0
        assert np.allclose(atom.value, np.linalg.svd(A, compute_uv=False)[:, 0], rtol=1e-14, atol=0)
    X.value = 2 * A  # same shape, new content
    assert np.allclose(atom.value, 2 * np.linalg.svd(A, compute_uv=False)[:, 0], rtol=1e-14, atol=0)


def test_sigma_min_value_follows_its_argument_and_anchor_after_the_memo():
    """``SigmaMin.numeric`` is remembered by the content of the argument and of the anchor: a new anchor or a new
    argument gives the new λmin(sym(Rᵀ A)) (numpy eigvalsh written here), and the result is a copy."""
    import cvxpy as cp
    import numpy as np
    from scipy.spatial.transform import Rotation

    import singval as sv

    def minorant(A, R):
        B = np.swapaxes(R, -1, -2) @ A
        return np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, -1, -2)))[..., 0]

    rng = np.random.default_rng(4)
    X = cp.Variable((4, 3, 3))
    R1, R2 = (Rotation.random(4, random_state=s).as_matrix() for s in (1, 2))
    atom = sv.sigma_min(X, R1)
    A = rng.normal(size=(4, 3, 3))
    X.value = A
    got = atom.value
    assert np.allclose(got, minorant(A, R1), rtol=1e-13, atol=1e-15)
    got[:] = 99.0
    assert np.allclose(atom.value, minorant(A, R1), rtol=1e-13, atol=1e-15)
    atom.anchor.value = R2  # same argument, new anchor
    assert np.allclose(atom.value, minorant(A, R2), rtol=1e-13, atol=1e-15)
    X.value = 3 * A
    assert np.allclose(atom.value, minorant(3 * A, R2), rtol=1e-13, atol=1e-15)
