"""The fused z- and dual update (admm/fused.py) gives the numpy lines' iterates to the last bit."""

from __future__ import annotations

import numpy as np
import pytest

from singval.apps.deformation import deform
from singval.mesh import bar
from singval.solvers.admm import fused, kernels
from singval.solvers.admm.projections import project_anchored_min, project_sigma_max_epigraph
from tests.solvers.admm.test_inexact import bend

pytestmark = pytest.mark.skipif(not fused.AVAILABLE, reason="numba not installed")


def _state(m: int, seed: int) -> dict[str, np.ndarray]:
    """Copies near a stretched map, some inside the bounds (the skip branches), some outside."""
    rng = np.random.default_rng(seed)
    A = np.eye(3) + 0.6 * rng.standard_normal((m, 3, 3))
    Q, _ = np.linalg.qr(rng.standard_normal((m, 3, 3)))
    R = Q * np.sign(np.linalg.det(Q))[:, None, None]
    st = dict(A=A, R=R)
    for c in ("1", "2"):
        st["Z" + c] = A + 0.2 * rng.standard_normal((m, 3, 3))
        st["U" + c] = 0.1 * rng.standard_normal((m, 3, 3))
        st["T" + c] = rng.uniform(0.3, 2.0, m)
        st["u" + c] = 0.05 * rng.standard_normal(m)
        st["t" + c] = rng.uniform(0.3, 2.0, m)
    return st


def _relaxed(st: dict[str, np.ndarray], alpha: float) -> tuple[np.ndarray, ...]:
    """The loop's over-relaxed points ``α A + (1 − α) Z_c`` and scalars ``α t_c + (1 − α) T_c``."""
    A = st["A"]
    return (alpha * A + (1 - alpha) * st["Z1"], alpha * A + (1 - alpha) * st["Z2"],
            alpha * st["t1"] + (1 - alpha) * st["T1"], alpha * st["t2"] + (1 - alpha) * st["T2"])


def _numpy_lines(st: dict[str, np.ndarray], alpha: float, fixed: bool) -> tuple[np.ndarray, ...]:
    """The loop's numpy update (loop.py, the unfused path), with the numpy projections as the reference."""
    A1, A2, s1, s2 = _relaxed(st, alpha)
    Z1, T1 = project_sigma_max_epigraph(A1 + st["U1"], s1 + st["u1"], fixed_t=fixed)
    Z2, T2 = project_anchored_min(A2 + st["U2"], s2 + st["u2"], st["R"], fixed_s=fixed)
    if fixed:
        T1, T2 = st["t1"].copy(), st["t2"].copy()
    return Z1, T1, Z2, T2, st["U1"] + (A1 - Z1), st["U2"] + (A2 - Z2), st["u1"] + (s1 - T1), st["u2"] + (s2 - T2)


def _kernel_lines(st: dict[str, np.ndarray], alpha: float, fixed: bool) -> tuple[np.ndarray, ...]:
    """The same with the numba projections (kernels.py), which the fused pass must reproduce bit for bit."""
    A1, A2, s1, s2 = _relaxed(st, alpha)
    Z1, T1 = kernels.project_sigma_max_epigraph3(A1 + st["U1"], s1 + st["u1"], fixed)
    Z2, T2 = kernels.project_anchored_min3(A2 + st["U2"], s2 + st["u2"], st["R"], fixed)
    if fixed:
        T1, T2 = st["t1"].copy(), st["t2"].copy()
    U1, U2, u1, u2 = st["U1"].copy(), st["U2"].copy(), st["u1"].copy(), st["u2"].copy()
    U1 += A1 - Z1
    U2 += A2 - Z2
    u1 += s1 - T1
    u2 += s2 - T2
    return Z1, T1, Z2, T2, U1, U2, u1, u2


def _fused(st: dict[str, np.ndarray], alpha: float, fixed: bool) -> tuple[np.ndarray, ...]:
    s = {k: v.copy() for k, v in st.items()}
    Z1, T1, Z2, T2 = fused.relax_project_dual3(s["A"], alpha, fixed, s["R"], s["Z1"], s["U1"], s["T1"], s["u1"],
                                               s["t1"], s["Z2"], s["U2"], s["T2"], s["u2"], s["t2"])
    for k in ("A", "R", "Z1", "Z2", "T1", "T2", "t1", "t2"):  # read only
        np.testing.assert_array_equal(s[k], st[k])
    return Z1, T1, Z2, T2, s["U1"], s["U2"], s["u1"], s["u2"]


@pytest.mark.parametrize("fixed", [False, True])
@pytest.mark.parametrize("m", [500, kernels.PARALLEL_MIN_ELEMENTS + 7])  # the serial and the parallel kernel
def test_fused_update_is_the_kernels_lines_bit_for_bit(m, fixed):
    st = _state(m, seed=m + fixed)
    want = _kernel_lines(st, 1.6, fixed)
    got = _fused(st, 1.6, fixed)
    for w, g in zip(want, got, strict=True):
        np.testing.assert_array_equal(g, w)
    Y1 = 1.6 * st["A"] + (1 - 1.6) * st["Z1"] + st["U1"]
    kept = np.all(got[0] == Y1, axis=(1, 2))  # elements already inside {σmax <= t}: Z = Y
    assert 0 < kept.sum() < m  # both the skip and the projection branch were taken


@pytest.mark.parametrize("fixed", [False, True])
def test_fused_update_matches_the_numpy_projections(fixed):
    st = _state(3000, seed=5)
    want = _numpy_lines(st, 1.6, fixed)
    got = _fused(st, 1.6, fixed)
    for w, g in zip(want, got, strict=True):
        np.testing.assert_allclose(g, w, rtol=0, atol=1e-10)


def test_a_solve_gives_the_same_map_fused_or_not():
    V, T = bar(5, 2, 2)
    runs = []
    for on in (True, False):
        res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver="SINGVAL_ADMM",
                     max_iters=4, tol=0.0, solver_options={"fused": on})
        runs.append(res)
    np.testing.assert_array_equal(runs[0].U, runs[1].U)
    assert runs[0].objective == runs[1].objective
    assert [r["objective"] for r in runs[0].iterations] == [r["objective"] for r in runs[1].iterations]
    s = np.linalg.svd(_differentials(V, T, runs[0].U), compute_uv=False)
    assert s[:, 0].max() > 0 and np.max(s[:, 0] / s[:, -1]) <= 1.3 * (1 + 1e-4)


def _differentials(V: np.ndarray, T: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Per-tet differentials ``A = E_U E_V⁻¹`` (edge matrices), written out here."""
    EV = (V[T[:, 1:]] - V[T[:, :1]]).transpose(0, 2, 1)
    EU = (U[T[:, 1:]] - U[T[:, :1]]).transpose(0, 2, 1)
    return EU @ np.linalg.inv(EV)


def test_eqc_with_an_energy_budget_gives_the_same_map_fused_or_not(monkeypatch):
    """eqc's third copy (the energy budget's ball) is updated after the fused pass: the same iterates to the last
    bit as the numpy lines, and the fused pass really ran with the budget's copy in place."""
    from singval.apps.handles import Handle
    from singval.apps.quasiconformal import extremal_quasiconformal
    from singval.mesh import cube
    from singval.solvers.admm import loop as admm_loop

    calls = {"fused": 0, "ball": 0}
    real_fused, real_ball = fused.relax_project_dual3, admm_loop.project_ball

    def count_fused(*a):
        calls["fused"] += 1
        return real_fused(*a)

    def count_ball(*a):
        calls["ball"] += 1
        return real_ball(*a)

    monkeypatch.setattr(admm_loop.fused, "relax_project_dual3", count_fused)
    monkeypatch.setattr(admm_loop, "project_ball", count_ball)
    V, T = cube(4)
    corners = np.flatnonzero(np.all((V.min(0) == V) | (V.max(0) == V), axis=1))
    targets = V[corners] + 0.6 * np.random.default_rng(1).standard_normal((8, 3))
    runs = []
    for on in (True, False):
        calls.update(fused=0, ball=0)
        res = extremal_quasiconformal(V, T, [Handle(corners, targets)], solver="SINGVAL_ADMM", init="aaap",
                                      max_outer=4, solver_options={"fused": on})
        runs.append((res, dict(calls)))
    (on_res, on_calls), (off_res, off_calls) = runs
    assert on_calls["fused"] > 0 and on_calls["ball"] == on_calls["fused"]  # fused, with the budget's copy
    assert off_calls["fused"] == 0 and off_calls["ball"] > 0
    np.testing.assert_array_equal(on_res.U, off_res.U)
    assert on_res.extra["k_history"] == off_res.extra["k_history"]
    s = np.linalg.svd(_differentials(V, T, on_res.U), compute_uv=False)
    assert np.all(np.linalg.det(_differentials(V, T, on_res.U)) > 0)
    assert np.max(s[:, 0] / s[:, -1]) <= on_res.extra["final_k"] * (1 + 1e-4)
