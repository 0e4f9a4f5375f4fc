"""``solve(preset=...)``: the solver tolerance preset; ``tolerance=`` is its deprecated old name."""

import warnings

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.errors import SolverError


def _problem():
    """min ||X - 2I||² with σmax(X) <= 1.5: the optimum is X = 1.5 I (a closed form)."""
    X = cp.Variable((3, 3))
    return cp.Problem(cp.Minimize(cp.sum_squares(X - 2 * np.eye(3))), [sv.sigma_max(X) <= 1.5]), X


def test_tolerance_is_a_deprecated_name_of_preset():
    prob, X = _problem()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new name warns about nothing
        new = sv.solve(prob, solver="SCS", preset="low")
    it_new = new.iterations[0].solver_iterations
    prob, X = _problem()
    with pytest.warns(DeprecationWarning, match=r"tolerance=.*preset="):
        old = sv.solve(prob, solver="SCS", tolerance="low")
    assert old.iterations[0].solver_iterations == it_new  # the same SCS options: the same run
    np.testing.assert_allclose(X.value, 1.5 * np.eye(3), atol=5e-3)  # eps 1e-3 (preset low)
    high, _ = _problem()
    res = sv.solve(high, solver="SCS", preset="high")
    assert res.iterations[0].solver_iterations > it_new  # the preset is honoured: eps 1e-7 takes longer


def test_preset_and_a_different_tolerance_is_an_error():
    prob, _ = _problem()
    with pytest.warns(DeprecationWarning), pytest.raises(SolverError, match="give preset= only"):
        sv.solve(prob, solver="CLARABEL", preset="high", tolerance="low")


def test_apps_take_preset_and_warn_on_tolerance():
    from singval.apps.deformation import deform
    from singval.apps.handles import Handle
    from singval.mesh import bar

    V, T = bar(3, 2, 2)
    lo = np.flatnonzero(V[:, 0] == V[:, 0].min())
    pulled = V[lo] + [0.0, 0.3, 0.0]
    kw = dict(energy="arap", constraint="bcd", k=2.0, solver="CLARABEL", max_iters=3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        new = deform(V, T, [Handle(lo, pulled, "moved")], preset="low", **kw)
    with pytest.warns(DeprecationWarning, match=r"deform\(tolerance="):
        old = deform(V, T, [Handle(lo, pulled, "moved")], tolerance="low", **kw)
    assert old.status == new.status == "certified"
    np.testing.assert_allclose(old.U, new.U, atol=1e-9)  # the same solves
