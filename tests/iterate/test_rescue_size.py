"""A rejected step is redone by the rescue solver only up to the size the backend declares; above, resumed.

Clarabel's redo of one inaccurate ADMM step ran over 15 min on 25.7k tets (frog-heart). SINGVAL_ADMM now
declares ``rescue_max_elements`` and ``resumes``: above that size the loop continues the ADMM's own solve
(``Session.resume``) and keeps it if it meets the bounds, else goes back to the last point that did.
"""

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest

import singval as sv
from singval.apps.deformation import deform
from singval.apps.handles import Handle, select_vertices
from singval.constraints import bcd, positions
from singval.energies import arap
from singval.iterate.rescue import rescue_solver
from singval.lowering.rewrite import Rewriter
from singval.maps import SimplicialMap
from singval.mesh import bar, element_differentials
from singval.solvers import registry
from singval.solvers.admm.backend import RESCUE_CONIC_MAX_ELEMENTS, AdmmBackend
from singval.solvers.base import Capabilities
from singval.solvers.cvxpy_backend import CvxpyBackend, CvxpySession

K = 2.0


def _ratios(A):
    s = np.linalg.svd(A, compute_uv=False)
    return s[:, 0] / s[:, -1]


def test_the_admm_declares_a_size_for_its_conic_rescue():
    caps = AdmmBackend.capabilities
    assert caps.resumes and caps.rescue_max_elements == RESCUE_CONIC_MAX_ELEMENTS
    assert rescue_solver(None, caps, AdmmBackend.name, RESCUE_CONIC_MAX_ELEMENTS) == caps.rescue_solver
    assert rescue_solver(None, caps, AdmmBackend.name, RESCUE_CONIC_MAX_ELEMENTS + 1) is None
    assert rescue_solver("SCS", caps, AdmmBackend.name, 10**6) == "SCS"  # a polish solver asked for is kept


def _bar_problem(iters):
    V, T = bar(8, 3, 3)
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)), name="fixed")
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)), name="moved")
    idx, tgt = np.concatenate([lo, hi]), np.concatenate([V[lo], V[hi] + [0.0, 3.0, 0.0]])
    fmap = SimplicialMap(V, T, U0=V)
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, 1.5) + positions(fmap, idx, tgt))
    return fmap, AdmmBackend().session(Rewriter(prob, anchor_mode="constant"), {"max_iters": iters, "adapt_every": 0})


def test_admm_resume_continues_the_solve_it_stopped():
    """20 iterations then resume = one solve of 40 (fixed ρ), bit for bit; a fresh 20 is far from it."""
    f1, s1 = _bar_problem(20)
    assert s1.solve().status == "optimal_inaccurate"
    s1.resume()
    f2, s2 = _bar_problem(40)
    s2.solve()
    f3, s3 = _bar_problem(20)
    s3.solve()
    np.testing.assert_array_equal(f1.U, f2.U)
    assert np.abs(f3.U - f2.U).max() > 1e-3


def test_a_capped_admm_step_above_the_rescue_size_is_not_redone_with_clarabel(monkeypatch):
    """The real ADMM capped at 20 iterations on a 168-tet bcd bend, declared too large for its conic rescue:
    no Clarabel solve, the rejected step resumed, the result certified by numpy SVD."""
    monkeypatch.setattr(AdmmBackend, "capabilities", replace(AdmmBackend.capabilities, rescue_max_elements=100))
    V, T = bar(8, 3, 3)
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)), name="fixed")
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)), name="moved")
    handles = [Handle(lo, V[lo], "fixed"), Handle(hi, V[hi] + [0.0, 3.0, 0.0], "moved")]
    res = deform(V, T, handles, energy="arap", constraint="bcd", k=1.5, init="rest", solver="SINGVAL_ADMM",
                 solver_options={"max_iters": 20}, max_iters=3)
    phases = [(r["phase"], r["index"]) for r in res.iterations]
    assert not any(p == "polish" for p, _ in phases)  # Clarabel never ran
    assert len(phases) > len(set(phases))  # a step solved twice: resumed
    A = element_differentials(V, T, res.U)
    assert _ratios(A).max() <= 1.5 * (1 + 1e-4) and np.all(np.linalg.det(A) > 0)
    assert res.status == "certified"


# ---- the loop's rules, on a backend that wraps Clarabel and breaks its first step on purpose

class _BreaksFirstStep(CvxpySession):
    """The first solve returns its point stretched out of the bound as ``optimal_inaccurate``; ``resume`` solves."""

    resumes_ok = True
    status = "optimal_inaccurate"
    calls: list[str] = []

    def solve(self, phase1=False):
        info = super().solve(phase1)
        type(self).calls.append("solve")
        if type(self).calls.count("solve") == 1:
            X = self.rewriter.problem.variables()[0]
            X.value = X.value @ np.diag([K * 1.3, 1.0, 1.0])
            info.status = type(self).status
        return info

    def resume(self):
        type(self).calls.append("resume")
        info = super().solve()
        if not type(self).resumes_ok:
            X = self.rewriter.problem.variables()[0]
            X.value = X.value @ np.diag([K * 1.3, 1.0, 1.0])
            info.status = "optimal_inaccurate"
        return info


class _Wrapped(CvxpyBackend):
    def __init__(self, name, caps):
        super().__init__("CLARABEL")
        self.name, self.capabilities = name, caps

    def probe(self):
        return None

    def bound_margin(self, options):
        return 0.0  # first-order in name only: no SCS-style margin or guard

    def session(self, rewriter, options, *, warm_start=True, verbose=False):
        cls = _BreaksFirstStep if self.name.startswith("TEST_BREAKS") else CvxpySession
        return cls(rewriter, "CLARABEL", options, warm_start=warm_start, verbose=verbose)


@pytest.fixture
def backend(monkeypatch):
    def add(max_elements, resumes_ok=True, status="optimal_inaccurate", first_order=False):
        caps = Capabilities(rescue_solver="TEST_RESCUE", rescue_max_elements=max_elements,
                            resumes=True, first_order=first_order)
        for b in (_Wrapped("TEST_BREAKS", caps), _Wrapped("TEST_RESCUE", Capabilities())):
            monkeypatch.setitem(registry._BACKENDS, b.name, b)
        monkeypatch.setattr(_BreaksFirstStep, "calls", [])
        monkeypatch.setattr(_BreaksFirstStep, "resumes_ok", resumes_ok)
        monkeypatch.setattr(_BreaksFirstStep, "status", status)
        registry._probe.cache_clear()
        return "TEST_BREAKS"

    yield add
    registry._probe.cache_clear()


def _problem(m=6):
    """``min Σ ||X_j - T_j||²`` s.t. ``σmax(X_j) <= K σmin(X_j)``, targets at distortion 3, start at 1.5."""
    T = np.stack([np.diag([3.0, 1.0, 1.0])] * m)
    X = cp.Variable((m, 3, 3), value=np.stack([np.diag([1.5, 1.0, 1.0])] * m))
    return cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_max(X) <= K * sv.sigma_min(X)]), X


@pytest.mark.parametrize("max_elements, redone_by", [(6, "rescue"), (5, "resume")])
def test_the_rescue_solver_only_up_to_the_declared_size(backend, max_elements, redone_by):
    name = backend(max_elements)
    prob, X = _problem(6)
    res = sv.solve(prob, solver=name, max_iters=1, tol=0.0)
    assert ("resume" in _BreaksFirstStep.calls) is (redone_by == "resume")
    assert any(r.phase == "polish" for r in res.iterations) is (redone_by == "rescue")
    assert _ratios(X.value).max() <= K * (1 + 1e-4)
    # either way the step taken is Clarabel's from the start's anchors: the optimum on the bound
    np.testing.assert_allclose(_ratios(X.value), K, rtol=1e-5)
    if redone_by == "resume":
        assert "resumed the step, which met them" in res.message


def test_a_resume_that_still_breaks_the_bound_goes_back_to_the_start(backend):
    name = backend(0, resumes_ok=False)
    prob, X = _problem(6)
    res = sv.solve(prob, solver=name, max_iters=1, tol=0.0)
    assert _BreaksFirstStep.calls == ["solve", "resume"]
    assert res.status == "stalled" and "resuming the step did not meet them either" in res.message
    np.testing.assert_allclose(X.value, np.stack([np.diag([1.5, 1.0, 1.0])] * 6))  # the start
    assert _ratios(X.value).max() <= K * (1 + 1e-4)


@pytest.mark.parametrize("first_order", [True, False])
def test_an_optimal_step_of_a_first_order_backend_is_judged_by_svd(backend, first_order):
    """SINGVAL_ADMM can call a map "optimal" that breaks the bound (after three tightenings of its SVD check):
    from a backend declaring ``first_order`` the loop judges it like an inaccurate one; an interior-point
    solver's optimal point is taken at its word (the final certificate still checks it)."""
    name = backend(0, status="optimal", first_order=first_order)
    prob, X = _problem(6)
    res = sv.solve(prob, solver=name, max_iters=1, tol=0.0)
    assert ("resume" in _BreaksFirstStep.calls) is first_order
    if first_order:
        assert "(optimal) violating the bounds" in res.message
        assert _ratios(X.value).max() <= K * (1 + 1e-4)
    else:
        assert _ratios(X.value).max() == pytest.approx(K * 1.3 * K, rel=1e-4)  # kept: Clarabel's optimum, stretched


def test_rescue_false_only_goes_back(backend):
    """``solve(rescue=False)`` (the repair's regional solves): no rescue solver, no resume, the start kept."""
    name = backend(10**6)
    prob, X = _problem(6)
    res = sv.solve(prob, solver=name, max_iters=1, tol=0.0, rescue=False)
    assert _BreaksFirstStep.calls == ["solve"]
    assert not any(r.phase == "polish" for r in res.iterations)
    assert res.status == "stalled" and "went back to the start" in res.message
    np.testing.assert_allclose(X.value, np.stack([np.diag([1.5, 1.0, 1.0])] * 6))
