"""Deformation and extremal quasiconformal apps on small meshes: certificates, paper facts, bad input."""

import sys
from pathlib import Path

import numpy as np
import pytest

from singval.apps.deformation import deform
from singval.apps.handles import Handle, rigid_targets, rotation_matrix, select_vertices
from singval.apps.quasiconformal import extremal_quasiconformal
from singval.errors import BoundError, MeshError, SingvalError
from singval.mesh import bar, cube, element_differentials, square

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import rx, ry  # noqa: E402


def test_figure2_handle_transform_matches_setups_formula():
    V, _ = bar(30, 5, 5)
    moved = select_vertices(V, box=((30, None, None), (None, None, None)))
    assert moved.size == 25
    R = rotation_matrix(3, [("x", -70), ("y", -45)])
    ours = rigid_targets(V[moved], rotation=R, center=[15, 3, 3], translation=[-15, 0, -2.5])
    M = rx(70) @ ry(45)
    c = np.floor((np.array([30, 5, 5]) + 1) / 2)
    ref = (M.T @ (V[moved] - c).T).T + c + np.array([30, 5, 5]) * [-0.5, 0, -0.5]
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def bend_handles(V):
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)), name="fixed")
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)), name="moved")
    return [Handle(lo, V[lo], "fixed"), Handle(hi, V[hi] + [0.0, 1.5, 0.0], "moved")]


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_bcd_deformation_is_certified_from_the_final_positions(solver):
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend_handles(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver=solver,
                 preset="high" if solver == "SCS" else "default")
    A = element_differentials(V, T, res.U)
    s = np.linalg.svd(A, compute_uv=False)
    assert res.status == "certified"
    assert np.max(s[:, 0] / s[:, -1]) <= 1.3 * (1 + 1e-4)
    assert np.all(np.linalg.det(A) > 0)
    assert res.certificate.summary()["max_distortion"] == pytest.approx(np.max(s[:, 0] / s[:, -1]))
    main = [r["objective"] for r in res.iterations if r["phase"] == "main"]
    assert np.all(np.diff(main) <= 1e-6 * max(1.0, abs(main[0])))


def test_scs_and_clarabel_agree_on_a_deformation():
    V, T = bar(5, 2, 2)
    objs = [deform(V, T, bend_handles(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver=s,
                   preset="high", max_iters=100, tol=1e-9).objective for s in ("CLARABEL", "SCS")]
    assert objs[1] == pytest.approx(objs[0], rel=1e-3)


def test_unconstrained_arap_exceeds_the_bound_that_bcd_keeps():
    V, T = bar(5, 2, 2)
    free = deform(V, T, bend_handles(V), energy="arap", init="aaap", solver="CLARABEL")
    bounded = deform(V, T, bend_handles(V), energy="arap", constraint=[("bcd", 1.3)], init="aaap", solver="CLARABEL")
    assert free.certificate.distortion.max() > 1.35
    assert bounded.certificate.distortion.max() <= 1.3 * (1 + 1e-4)
    assert bounded.objective >= free.objective - 1e-9  # a constraint cannot lower the minimum


def test_eqc_k_sequence_is_monotone_and_certified_and_beats_lscm():
    V, T = square(5)
    corners = select_vertices(V, indices=np.flatnonzero(np.all((V.min(0) == V) | (V.max(0) == V), axis=1)))
    rng = np.random.default_rng(0)
    handles = [Handle(corners, V[corners] + 0.25 * rng.standard_normal((4, 2)), "corners")]
    eq = extremal_quasiconformal(V, T, handles, solver="CLARABEL", init="aaap")
    ks = np.array(eq.extra["k_history"])
    assert np.all(np.diff(ks) <= 1e-9)
    assert eq.status == "certified"
    assert eq.certificate.distortion.max() <= ks[-1] * (1 + 1e-9)
    ls = deform(V, T, handles, energy="lscm", init="aaap", solver="CLARABEL")
    assert eq.certificate.distortion.max() < ls.certificate.distortion.max()


def test_eqc_on_a_small_cube_keeps_every_tet_near_the_max():
    V, T = cube(4)
    corners = np.flatnonzero(np.all((V.min(0) == V) | (V.max(0) == V), axis=1))
    rng = np.random.default_rng(1)
    res = extremal_quasiconformal(V, T, [Handle(corners, V[corners] + 0.6 * rng.standard_normal((8, 3)))],
                                  solver="CLARABEL", init="aaap")
    assert res.ok and res.certificate.flips == 0
    assert res.extra["k_monotone"]
    assert not res.extra["budget_active"]


def test_bad_inputs_are_reported():
    V, T = bar(4, 2, 2)
    h = bend_handles(V)
    with pytest.raises(BoundError):
        deform(V, T, h, constraint="bcd", k=0.9)
    with pytest.raises(SingvalError, match="Unknown energy"):
        deform(V, T, h, energy="nope")
    with pytest.raises(SingvalError, match="Unknown constraint"):
        deform(V, T, h, constraint="xyz", k=2)
    clash = [Handle(np.array([0]), V[[0]]), Handle(np.array([0]), V[[0]] + 1.0)]
    with pytest.raises(SingvalError, match="several handles"):
        deform(V, T, clash)
    with pytest.raises(MeshError, match="no vertex"):
        select_vertices(V, box=((100, None, None), (None, None, None)))
    with pytest.raises(MeshError, match="out of range"):
        select_vertices(V, indices=[0, 10_000])
    with pytest.raises(BoundError):
        extremal_quasiconformal(V, T, h, k0=0.5)
    with pytest.raises(BoundError, match="max_outer"):
        extremal_quasiconformal(V, T, h, max_outer=0)


def test_value_of_reads_a_leaf_or_says_it_has_no_value():
    import cvxpy as cp

    from singval.apps.common import value_of

    k = cp.Parameter(nonneg=True, value=2.5, name="k")
    assert value_of(k) == 2.5 and value_of(k).dtype == np.float64
    x = cp.Variable(3, name="x")
    with pytest.raises(SingvalError, match="x has no value yet"):
        value_of(x)
    x.value = np.array([1, 2, 3])
    np.testing.assert_array_equal(value_of(x), [1.0, 2.0, 3.0])
