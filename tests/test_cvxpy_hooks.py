"""Canaries: one test per CVXPY internal that singval relies on (pyproject pins ``cvxpy>=1.9,<1.10``).

An upgrade that changes one of them fails here, in the test named for the hook, with the place in
singval that uses it. When raising the pin, run this file first.
"""

from __future__ import annotations

import inspect
from importlib import metadata

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.errors import ParameterValueError


def test_cvxpy_is_the_pinned_minor_version():
    version = metadata.version("cvxpy")
    assert version.startswith("1.9."), (
        f"cvxpy {version} is outside the pin >=1.9,<1.10 (pyproject.toml): the hooks tested in this file are "
        "1.9's internals; check each before raising the pin.")


def test_problem_solver_cache_carries_scs_warm_starts():
    """``CvxpySession.solve`` sets ``prob._solver_cache`` to its own dict before ``chain.solve_via_data``, so a
    rewritten problem (a new object each iteration) warm-starts SCS from the previous solve (decision 14)."""
    x = cp.Variable(2)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(x - 1)), [x >= 0])
    data, chain, inverse = prob.get_problem_data("SCS", canon_backend="SCIPY", verbose=False, solver_opts={})
    assert isinstance(prob._solver_cache, dict), "cvxpy.Problem has no dict _solver_cache any more"
    cache: dict = {}
    prob._solver_cache = cache
    raw = chain.solve_via_data(prob, data, warm_start=True, verbose=False, solver_opts={})
    prob.unpack_results(raw, chain, inverse)
    assert "SCS" in cache and {"x", "y", "s"} <= set(cache["SCS"]), \
        "SCS no longer stores its warm start in problem._solver_cache['SCS'] (singval/solvers/cvxpy_backend.py)"
    np.testing.assert_allclose(x.value, [1, 1], atol=1e-3)


def test_leaf_validate_value_is_the_value_setter_hook():
    """``Anchor`` (singval/atoms/anchor.py) overrides ``Leaf._validate_value(val, sparse_path=False)`` to reject
    values that are not rotations; CVXPY must call it from the ``value`` setter."""
    from cvxpy.expressions.leaf import Leaf

    params = list(inspect.signature(Leaf._validate_value).parameters)
    assert params == ["self", "val", "sparse_path"], f"Leaf._validate_value signature changed: {params}"
    anchor = sv.Anchor(shape=(3, 3))
    with pytest.raises(ParameterValueError, match="not a rotation"):
        anchor.value = 2 * np.eye(3)
    anchor.value = np.eye(3)[[1, 0, 2]] * np.array([1, 1, -1])  # a rotation (det +1) is accepted
    assert np.linalg.det(anchor.value) == pytest.approx(1.0)


def test_psd_atoms_is_the_list_cone_prediction_reads():
    """``register_canonicalizers`` (singval/atoms/canon.py) appends SigmaMax/SigmaMin to ``cvxpy.atoms.PSD_ATOMS``
    in place; the cone prediction (``problem_form``) must read that same list object."""
    import cvxpy.atoms
    from cvxpy.problems import problem_form

    from singval.atoms.sigma_max import SigmaMax
    from singval.atoms.sigma_min import SigmaMin

    assert problem_form.PSD_ATOMS is cvxpy.atoms.PSD_ATOMS, "problem_form no longer shares cvxpy.atoms.PSD_ATOMS"
    assert SigmaMax in cvxpy.atoms.PSD_ATOMS and SigmaMin in cvxpy.atoms.PSD_ATOMS
    X = cp.Variable((2, 2))
    target = np.array([[3.0, 1.0], [0.0, 2.0]])
    prob = cp.Problem(cp.Minimize(sv.sigma_max(X)), [X == target])  # noqa: SIM300 (ndarray == Variable broadcasts)
    prob.solve(solver="SCS", eps_abs=1e-8, eps_rel=1e-8)
    assert prob.value == pytest.approx(np.linalg.svd(target, compute_uv=False)[0], rel=1e-5)


def test_canon_methods_is_the_table_dcp2cone_uses():
    """``register_canonicalizers`` adds entries to ``dcp2cone.canonicalizers.CANON_METHODS``; ``Dcp2Cone`` must look
    canonicalisers up in that same dict."""
    from cvxpy.reductions.dcp2cone import dcp2cone
    from cvxpy.reductions.dcp2cone.canonicalizers import CANON_METHODS

    from singval.atoms.sigma_max import SigmaMax

    assert SigmaMax in CANON_METHODS
    assert dcp2cone.Dcp2Cone().cone_canon_methods is CANON_METHODS, "Dcp2Cone reads another canonicaliser table"


def test_problem_status_and_value_are_the_private_fields_the_loop_sets():
    """``singval.solve`` sets ``problem._status`` and ``problem._value`` (singval/iterate/loop.py, ``_finish``)."""
    prob = cp.Problem(cp.Minimize(cp.Variable()))
    prob._status, prob._value = cp.OPTIMAL_INACCURATE, 2.5
    assert prob.status == cp.OPTIMAL_INACCURATE and prob.value == 2.5


def test_expression_copy_passes_get_data_to_the_constructor():
    """The Rewriter (singval/lowering/rewrite.py) rebuilds nodes with ``node.copy(new_args)``; for ``SigmaMin``
    the anchor survives only through ``get_data()`` being appended to the constructor's arguments."""
    X, Y = cp.Variable((2, 3, 3)), cp.Variable((2, 3, 3))
    atom = sv.sigma_min(X)
    copy = atom.copy([Y])
    assert type(copy) is type(atom) and copy.args[0] is Y and copy.anchor is atom.anchor


def test_expression_classes_the_admm_extractor_matches():
    """``singval/solvers/admm/extract.py`` recognises the tagged structure by these classes and module paths."""
    from cvxpy.atoms.affine.add_expr import AddExpression
    from cvxpy.atoms.affine.binary_operators import MulExpression, multiply
    from cvxpy.constraints import Inequality

    x = cp.Variable(3)
    A = np.ones((2, 3))
    assert isinstance(x + 1, AddExpression)
    assert isinstance(A @ x, MulExpression)
    assert isinstance(cp.multiply(np.ones(3), x), multiply)
    assert isinstance(x <= 1, Inequality)


def test_sdp_capable_solvers_are_read_from_solver_map_conic():
    """``sdp_capable_cvxpy_solvers`` (singval/solvers/cvxpy_backend.py) reads ``SOLVER_MAP_CONIC`` and each
    solver's ``SUPPORTED_CONSTRAINTS`` for PSD / SvecPSD."""
    from cvxpy.constraints import PSD, SvecPSD
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC

    for name in ("SCS", "CLARABEL"):
        supported = SOLVER_MAP_CONIC[name].SUPPORTED_CONSTRAINTS
        assert PSD in supported or SvecPSD in supported, f"{name} no longer lists a PSD cone"


def test_problem_data_api_takes_the_arguments_the_session_passes():
    """``CvxpySession.solve``: ``get_problem_data(solver, canon_backend=, verbose=, solver_opts=)``,
    ``chain.solve_via_data(prob, data, warm_start=, verbose=, solver_opts=)``, ``unpack_results(raw, chain, inv)``."""
    from cvxpy.reductions.solvers.solving_chain import SolvingChain

    data_params = set(inspect.signature(cp.Problem.get_problem_data).parameters)
    assert {"solver", "canon_backend", "verbose", "solver_opts"} <= data_params
    via = set(inspect.signature(SolvingChain.solve_via_data).parameters)
    assert {"problem", "data", "warm_start", "verbose", "solver_opts"} <= via
    assert list(inspect.signature(cp.Problem.unpack_results).parameters)[1:] == ["solution", "chain", "inverse_data"]


def test_solver_stats_is_the_private_field_solve_method_sets():
    """``problem.solve(method="singval")`` (``singval/__init__.py``) stores its Result in
    ``problem._solver_stats = SolverStats(..., extra_stats=...)``, read back through ``problem.solver_stats``."""
    from cvxpy.problems.problem import SolverStats

    assert set(inspect.signature(SolverStats).parameters) >= {"solver_name", "solve_time", "num_iters", "extra_stats"}
    prob = cp.Problem(cp.Minimize(0))
    stats = SolverStats(solver_name="X", solve_time=1.0, num_iters=2, extra_stats={"k": 3})
    prob._solver_stats = stats
    assert prob.solver_stats is stats, "Problem.solver_stats no longer reads problem._solver_stats"
    assert stats.extra_stats == {"k": 3} and stats.num_iters == 2
