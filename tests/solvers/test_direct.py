"""Direct assembly of the anchored rows (singval.solvers.direct): one CVXPY compile, the same Result."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import singval as sv
import singval.solvers.direct as direct
from singval.lowering.rewrite import Rewriter


def _problem(m=5, seed=3, fixed=0):
    """Targets rotated by up to 170°, scaled: σmax and σmin bounds both active at the optimum."""
    rng = np.random.default_rng(seed)
    axes = rng.standard_normal((m, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    T = Rotation.from_rotvec(np.radians(rng.uniform(20, 170, m))[:, None] * axes).as_matrix()
    T = T * rng.uniform(0.3, 2.5, (m, 1, 3))  # column scales outside [0.5, 1.5]
    X = cp.Variable((m, 3, 3))
    cons = [sv.sigma_max(X) <= 1.5, sv.sigma_min(X) >= 0.5]
    if fixed:
        cons.append(X[:, :, :fixed] == T[:, :, :fixed])
    return cp.Problem(cp.Minimize(cp.sum_squares(X - T)), cons), X


def _compiles(monkeypatch):
    calls = []
    real = cp.Problem.get_problem_data

    def counting(self, *args, **kwargs):
        calls.append(1)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "get_problem_data", counting)
    return calls


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_direct_gives_the_result_of_a_compile_per_iteration(solver, monkeypatch):
    from singval.solvers import usable_solvers

    usable_solvers()  # the probes' tiny solves happen before compiles are counted
    runs = {}
    for mode in ("cvxpy", "direct"):
        monkeypatch.setattr(direct, "DIRECT_MAX_ANCHORS", 0 if mode == "cvxpy" else 256)
        prob, X = _problem()
        calls = _compiles(monkeypatch)
        res = sv.solve(prob, solver=solver)
        runs[mode] = (res, np.array(X.value), len(calls))
        monkeypatch.undo()
    (ref, X_ref, n_ref), (ours, X_ours, n_ours) = runs["cvxpy"], runs["direct"]
    assert ours.status == ref.status == "converged"
    assert n_ref == len(ref.iterations) and n_ours == 1  # CVXPY compiled once instead of once per solve
    assert len(ours.iterations) == len(ref.iterations)
    tol = 1e-7 if solver == "CLARABEL" else 1e-4
    assert ours.objective == pytest.approx(ref.objective, rel=tol, abs=tol)
    np.testing.assert_allclose(X_ours, X_ref, atol=1e-5 if solver == "CLARABEL" else 1e-3)  # loop tol 1e-6 on f
    # the bounds hold by numpy SVD of the returned matrices, and both bounds are active
    s = np.linalg.svd(X_ours, compute_uv=False)
    assert s.max() <= 1.5 + 10 * tol and s.min() >= 0.5 - 10 * tol
    assert s.max() > 1.5 - 1e-3 and s.min() < 0.5 + 1e-3
    assert np.all(np.linalg.det(X_ours) > 0)


def test_direct_runs_phase1_with_its_own_compile():
    """Identity anchors exclude every point meeting the fixed columns: phase-I (a second anchor-free
    program) repairs them, then the main problem is solved; each phase compiled once."""
    rng = np.random.default_rng(0)
    axes = rng.standard_normal((4, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    T = Rotation.from_rotvec(np.radians(170) * axes).as_matrix() * 1.5
    X = cp.Variable((4, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [X[:, :, :1] == T[:, :, :1], sv.sigma_min(X) >= 1.0])
    res = sv.solve(prob, solver="CLARABEL")
    assert any(r.phase == "phase1" for r in res.iterations) and res.status == "converged"
    s = np.linalg.svd(X.value, compute_uv=False)
    assert s.min() >= 1 - 1e-6 and np.all(np.linalg.det(X.value) > 0)
    assert res.objective == pytest.approx(0.0, abs=1e-6)  # the target itself is feasible


def test_anchor_used_outside_sigma_min_is_compiled_per_iteration():
    """An anchor in the objective (ARAP-like ||X − R||²) would go stale in a once-compiled program."""
    X = cp.Variable((3, 3, 3))
    anchor = sv.Anchor(shape=(3, 3, 3), expr=X)
    T = np.stack([np.eye(3) * 2.0] * 3)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - anchor) + cp.sum_squares(X - T)),
                      [sv.sigma_min(X, anchor=anchor) >= 1.0])
    assert not direct.direct_supported(Rewriter(prob), "CLARABEL")
    plain, Y = _problem(3)
    assert direct.direct_supported(Rewriter(plain), "CLARABEL")
    assert not direct.direct_supported(Rewriter(plain, anchor_mode="parameter"), "CLARABEL")
