"""The loop asks a backend what it can do (``Capabilities``), never its name.

Each test registers a backend under a made-up name that wraps Clarabel and declares one capability,
and checks that the loop follows the declaration: phase-I handed to the session's ``phase1_solver()``, a rescue
after an ``infeasible_inaccurate`` that only means "gave up", the polish solver at preset ``high``.
"""

import ast
from dataclasses import replace
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import singval as sv
import singval.iterate
from singval.errors import InfeasibleError, SolverError
from singval.solvers import registry
from singval.solvers.base import Capabilities
from singval.solvers.cvxpy_backend import CvxpyBackend, CvxpySession


class _NoPhase1Session(CvxpySession):
    """Hands phase-I to the backend named by ``delegate`` (as SINGVAL_ADMM does for small problems)."""

    delegate = "CLARABEL"

    def phase1_solver(self):
        return self.delegate

    def solve(self, phase1=False):
        if phase1:
            raise AssertionError("phase-I must go to the session's phase1_solver()")
        return super().solve(phase1)


class _GivesUpSession(CvxpySession):
    def solve(self, phase1=False):
        info = super().solve(phase1)
        info.status = "infeasible_inaccurate"  # as a first-order method at its iteration cap
        return info


class _Wrapped(CvxpyBackend):
    """Clarabel under another name, with the capabilities and session class given."""

    def __init__(self, name, caps, session_cls=CvxpySession):
        super().__init__("CLARABEL")
        self.name = name
        self.capabilities = caps
        self._cls = session_cls

    def probe(self):
        return None  # Clarabel's own probe runs under its own name

    def session(self, rewriter, options, *, warm_start=True, verbose=False):
        return self._cls(rewriter, "CLARABEL", options, warm_start=warm_start, verbose=verbose)


@pytest.fixture
def register(monkeypatch):
    def add(backend):
        monkeypatch.setitem(registry._BACKENDS, backend.name, backend)
        registry._probe.cache_clear()
        return backend.name

    yield add
    registry._probe.cache_clear()


def _infeasible_start(m=5, seed=1):
    """Targets rotated by 170° with their first column imposed: the identity anchors exclude every feasible point."""
    rng = np.random.default_rng(seed)
    axes = rng.standard_normal((m, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    T = Rotation.from_rotvec(np.radians(170) * axes).as_matrix() * 1.5
    X = cp.Variable((m, 3, 3))
    return cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [X[:, :, :1] == T[:, :, :1], sv.sigma_min(X) >= 1]), X


def _feasible_start(m=4):
    """σmin(X) >= 0.5 with X = 0.9 I feasible at identity anchors; the optimum is X = T (σ = 1.2)."""
    T = np.stack([Rotation.from_rotvec([0, 0, 0.2 * j]).as_matrix() * 1.2 for j in range(m)])
    X = cp.Variable((m, 3, 3), value=np.stack([0.9 * np.eye(3)] * m))
    return cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_min(X) >= 0.5]), X, T


def test_phase1_goes_to_the_solver_the_session_names(register):
    name = register(_Wrapped("TEST_NO_PHASE1", Capabilities(), _NoPhase1Session))
    prob, X = _infeasible_start()
    res = sv.solve(prob, solver=name)
    assert res.solver == name and any(r.phase == "phase1" for r in res.iterations)
    cert = sv.certify(X.value, sigma_min=1.0, orientation=True)
    assert cert.sigma_min.min() >= 1 - 1e-5 and cert.flips == 0


def test_a_named_phase1_solver_that_is_not_usable_is_a_solver_error(register, monkeypatch):
    monkeypatch.setattr(_NoPhase1Session, "delegate", "NO_SUCH_SOLVER")
    name = register(_Wrapped("TEST_NO_PHASE1", Capabilities(), _NoPhase1Session))
    prob, _ = _infeasible_start()
    with pytest.raises(SolverError, match="NO_SUCH_SOLVER"):
        sv.solve(prob, solver=name)


def test_giving_up_from_a_feasible_start_is_rescued_only_when_declared(register):
    caps = Capabilities(gives_up_infeasible=True, rescue_solver="CLARABEL")
    name = register(_Wrapped("TEST_GIVES_UP", caps, _GivesUpSession))
    prob, X, T = _feasible_start()
    res = sv.solve(prob, solver=name)
    assert [(r.phase, r.status) for r in res.iterations] == [("start", "infeasible_inaccurate"),
                                                             ("polish", "optimal")]
    assert res.status == "stalled" and "redid the step" in res.message
    np.testing.assert_allclose(X.value, T, atol=1e-5)  # Clarabel's step from the start: the optimum itself

    plain = register(_Wrapped("TEST_GIVES_UP_PLAIN", replace(caps, gives_up_infeasible=False), _GivesUpSession))
    prob, X, T = _feasible_start()
    with pytest.raises(InfeasibleError):  # taken at its word: phase-I, whose main problem stays "infeasible"
        sv.solve(prob, solver=plain, phase1="never")


@pytest.mark.parametrize("preset, polished", [("high", True), ("default", False)])
def test_polish_auto_uses_the_declared_polish_solver_at_preset_high(register, preset, polished):
    name = register(_Wrapped("TEST_POLISHED", Capabilities(polish_solver="CLARABEL")))
    prob, X, T = _feasible_start()
    res = sv.solve(prob, solver=name, preset=preset)
    assert (res.iterations[-1].phase == "polish") is polished
    np.testing.assert_allclose(X.value, T, atol=1e-5)


def test_the_loop_names_no_backend():
    """No solver name appears as a string in the loop's package (it asks the capabilities)."""
    names = {"SCS", "CLARABEL", "SINGVAL_ADMM", "MOSEK", "CVXOPT"}
    for path in Path(singval.iterate.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        docstrings = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
                words = set(node.value.upper().replace("'", " ").replace('"', " ").split())
                assert not words & names, f"{path.name}:{node.lineno} names a backend: {node.value!r}"


def test_backends_declare_their_capabilities():
    admm = registry.get_backend("SINGVAL_ADMM").capabilities
    assert admm.phase1 and admm.first_order and admm.gives_up_infeasible and admm.rescue_solver == "CLARABEL"
    assert registry.get_backend("SCS").capabilities.first_order
    assert registry.get_backend("SCS").capabilities.warm_start
    clarabel = registry.get_backend("CLARABEL")
    assert clarabel.capabilities.phase1 and not clarabel.capabilities.first_order
    assert clarabel.bound_margin({}) == 0.0
