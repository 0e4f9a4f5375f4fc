"""Reprs of results are short and carry the certified facts; Jupyter gets the same facts as HTML."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.display import brief, facts_repr, sparkline_svg


@pytest.fixture(scope="module")
def readme_problem():
    """The README's five-line example: 100 anchored 3x3 matrices."""
    T = np.random.default_rng(0).standard_normal((100, 3, 3))
    X = cp.Variable((100, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_max(X) <= 1.5, sv.sigma_min(X) >= 0.5])
    value = prob.solve(method="singval", solver="CLARABEL")
    return prob, X, value, T


def test_result_repr_is_short_and_has_the_certified_facts(readme_problem):
    prob, X, _, _ = readme_problem
    res = prob.singval_result
    text = repr(res)
    assert len(text) < 400 and "\n" not in text  # 100 anchors and every iteration record stay out
    # the facts an independent SVD gives
    s = np.linalg.svd(X.value, compute_uv=False)
    assert f"[{s[:, -1].min():.6g}, {s[:, 0].max():.6g}]" in text
    assert f"status={res.status}" in text and "solver=CLARABEL" in text
    assert f"iterations={res.n_iterations}" in text and "(100 matrices)" in text
    assert f"flips={int(np.sum(np.linalg.det(X.value) < 0))}" in text
    assert str(res) == text


def test_result_html_has_a_table_and_a_sparkline(readme_problem):
    prob, _, _, _ = readme_problem
    res = prob.singval_result
    page = res._repr_html_()
    assert page.count("<tr>") >= 6 and "CLARABEL" in page
    if res.n_iterations >= 2:
        assert "<polyline" in page and page.count(",") >= res.n_iterations


def test_solve_method_returns_the_value_like_cvxpy(readme_problem):
    prob, X, value, T = readme_problem
    assert isinstance(value, float) and value == pytest.approx(prob.value)
    assert value == pytest.approx(float(np.sum((X.value - T) ** 2)), rel=1e-6)


def test_certificate_repr_summarises_the_arrays():
    A = np.random.default_rng(1).standard_normal((5000, 3, 3))
    cert = sv.certify(A, sigma_max=10.0, orientation=True)
    text = repr(cert)
    assert len(text) < 300
    s = np.linalg.svd(A, compute_uv=False)
    assert "matrices=5000" in text and f"flips={int(np.sum(np.linalg.det(A) < 0))}" in text
    assert f"{s[:, 0].max():.6g}" in text
    assert "<table>" in cert._repr_html_()


def test_map_result_repr(tmp_path):
    from singval.apps.deformation import deform  # noqa: F401  (the app exists)
    from singval.apps.result import MapResult
    from singval.mesh import bar

    mesh = bar(6, 2, 2)
    V, T = mesh
    U = V * np.array([1.0, 1.0, 2.0])
    A = sv.certify(np.tile(np.diag([1.0, 1.0, 2.0]), (len(T), 1, 1)), distortion=2.0, orientation=True)
    res = MapResult(app="deformation", V=V, T=T, U=U, certificate=A, status="certified", objective=1.25,
                    solver="CLARABEL", solver_version="x", iterations=[{"phase": "main", "objective": 2.0},
                                                                       {"phase": "main", "objective": 1.25}])
    text = repr(res)
    assert len(text) < 400 and "status=certified" in text and "max_distortion=2" in text
    assert f"{len(V)} vertices, {len(T)} elements" in text and "iterations=2" in text
    assert "<polyline" in res._repr_html_()


def test_brief_and_sparkline_helpers():
    assert brief(np.zeros((100, 3, 3))) == "array(100, 3, 3)"
    assert brief(0.1234567891) == "0.123457"
    assert brief(list(range(10))) == "[10 items]"
    assert facts_repr("X", {"a": 1, "b": None, "c": ""}) == "X(a=1)"
    assert sparkline_svg([1.0]) == ""
    pts = sparkline_svg([3.0, 2.0, 1.0], width=100, height=20).split('points="')[1].split('"')[0].split()
    ys = [float(p.split(",")[1]) for p in pts]
    assert ys[0] < ys[1] < ys[2]  # decreasing values are drawn going down (SVG y grows downwards)
