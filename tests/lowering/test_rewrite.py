"""The Rewriter reuses the same epigraph and slack variables across rewrites (warm starts rely on it)."""

import cvxpy as cp
import numpy as np
import pytest
from cvxpy.constraints import PSD

import singval as sv
from singval.lowering import Rewriter
from singval.rotations import project_to_rotations


def _problem(m=4, seed=0):
    rng = np.random.default_rng(seed)
    T = rng.standard_normal((m, 3, 3))
    X = cp.Variable((m, 3, 3))
    smax = sv.sigma_max(X)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T) + cp.sum(smax)), [smax <= 2.0, sv.sigma_min(X) >= 0.2])
    return prob, X, T


def _epigraphs(prob):
    return {v.name(): v for v in prob.variables() if v.name().startswith("sv_")}


def _scs_data(prob):
    data, _, _ = prob.get_problem_data("SCS", canon_backend="SCIPY")
    return data


def test_rewrites_share_epigraph_variables_and_structure_across_anchors():
    prob, X, T = _problem()
    rw = Rewriter(prob)
    first = rw.rewrite()
    data1 = _scs_data(first)
    anchor = rw.anchors[0]
    anchor.value = project_to_rotations(np.random.default_rng(1).standard_normal(anchor.shape))
    second = rw.rewrite()
    assert second is not first
    e1, e2 = _epigraphs(first), _epigraphs(second)
    assert set(e1) == {"sv_t0", "sv_s1"} and all(e1[k] is e2[k] for k in e1)  # the same objects
    assert [v.id for v in first.variables()] == [v.id for v in second.variables()]
    data2 = _scs_data(second)
    assert data1["A"].shape == data2["A"].shape and str(data1["dims"]) == str(data2["dims"])
    assert not np.allclose(data1["A"].toarray(), data2["A"].toarray())


def test_one_atom_used_twice_is_one_epigraph_and_one_batched_lmi():
    prob, X, T = _problem(m=5)
    rewritten = Rewriter(prob).rewrite()
    psd = [c for c in rewritten.constraints if isinstance(c, PSD)]
    assert [c.args[0].shape for c in psd] == [(5, 6, 6), (5, 3, 3)]  # sigma_max once, sigma_min once


def test_phase1_rewrites_share_slacks_and_epigraphs_with_the_main_ones():
    prob, X, T = _problem()
    rw = Rewriter(prob)
    main = rw.rewrite()
    p1a, p1b = rw.rewrite(phase1=True), rw.rewrite(phase1=True)
    slacks = [v for v in p1a.variables() if v.name().startswith("sv_slack")]
    assert len(slacks) == 1 and slacks[0] is rw.slacks[0]
    assert [v.id for v in p1a.variables()] == [v.id for v in p1b.variables()]
    assert _epigraphs(main)["sv_s1"] is _epigraphs(p1a)["sv_s1"]


def test_constant_mode_bakes_the_anchor_value_at_rewrite_time():
    """Each rewrite holds the anchors' values of that moment (the LMI is R^T X - s I with R constant)."""
    prob, X, T = _problem(m=2)
    rw = Rewriter(prob)
    X.value = np.random.default_rng(4).standard_normal((2, 3, 3))
    before = rw.rewrite()
    anchor = rw.anchors[0]
    R_old = anchor.value.copy()
    anchor.value = project_to_rotations(X.value)
    after = rw.rewrite()
    s = _epigraphs(before)["sv_s1"]
    s.value = np.array([0.3, -0.1])

    def lmi_value(problem):
        return next(c for c in problem.constraints if isinstance(c, PSD) and c.args[0].shape == (2, 3, 3)).args[0].value

    for problem, R in ((before, R_old), (after, anchor.value)):
        dense = np.stack([R[j].T @ X.value[j] - s.value[j] * np.eye(3) for j in range(2)])
        np.testing.assert_allclose(lmi_value(problem), dense, atol=1e-12)


def test_parameter_mode_returns_the_same_problem_every_time():
    prob, X, T = _problem()
    rw = Rewriter(prob, anchor_mode="parameter")
    assert rw.rewrite() is rw.rewrite() and rw.rewrite(phase1=True) is rw.rewrite(phase1=True)
    assert rw.rewrite() is not rw.rewrite(phase1=True)
    assert rw.anchors[0] in rw.rewrite().parameters()


def test_loop_solves_reuse_the_variables_of_the_first_rewrite():
    """Through singval.solve with SCS warm starts: the epigraph variable of iteration 1 is the one that
    holds the final value (the rewritten problems of all iterations share it)."""
    prob, X, T = _problem(m=3, seed=2)
    rw = Rewriter(prob)
    t_var = rw.expansion(rw.atoms[0]).epigraph
    assert rw.expansion(rw.atoms[0]).epigraph is t_var  # created once
    with pytest.raises(KeyError):
        _epigraphs(prob)["sv_t0"]  # the user's problem is not modified


def test_objective_scale_multiplies_the_main_objective_not_phase1s_sum_of_slacks():
    """Phase-I's objective is the plain sum of the slacks whatever ``objective_scale`` (SCS's n_cones scale on a
    sum of slacks made the bsi bar's first phase-I solve take 13,000 SCS iterations instead of 1,350)."""
    prob, X, T = _problem(m=3, seed=5)
    rw = Rewriter(prob, objective_scale=7.0)
    main, p1 = rw.rewrite(), rw.rewrite(phase1=True)
    rng = np.random.default_rng(6)
    X.value = rng.standard_normal((3, 3, 3))
    for v in main.variables():
        if v.name().startswith("sv_"):
            v.value = np.abs(rng.standard_normal(v.shape))
    slack = rw.slacks[0]
    slack.value = np.array([0.25, 0.5, 1.5])
    t = _epigraphs(main)["sv_t0"].value
    expected_main = 7.0 * (np.sum((X.value - T) ** 2) + np.sum(t))  # the objective with sigma_max -> its epigraph
    assert main.objective.value == pytest.approx(expected_main, rel=1e-12)
    assert p1.objective.value == pytest.approx(2.25, rel=1e-12)
    assert rw.scale_of(False) == 7.0 and rw.scale_of(True) == 1.0
