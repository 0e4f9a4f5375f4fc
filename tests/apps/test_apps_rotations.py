"""Rotation averaging (paper §6.3) against independent references: scipy's Slerp, closed-form
one-axis geodesics, a Riemannian gradient-descent Karcher mean with scipy's log/exp (``as_rotvec`` /
``from_rotvec``; ``tests/rotation_refs.py``, which the benchmark uses too), and scipy's chordal ``Rotation.mean``."""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from singval.apps import rotations as rot
from singval.errors import ParameterValueError, ShapeError
from singval.rotations import geodesic_angle

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared references
from rotation_refs import cluster as shared_cluster  # noqa: E402
from rotation_refs import riemannian_mean, slerp  # noqa: E402


def deg(a):
    return float(np.degrees(np.max(a)))


def rz(angle_deg):
    return Rotation.from_euler("z", angle_deg, degrees=True).as_matrix()


def cluster(k, spread_deg, seed):
    return shared_cluster(np.random.default_rng(seed), k, spread_deg)


# ----------------------------------------------------------------------------------- geodesics
@pytest.mark.parametrize("a, b, n", [(0.0, 170.0, 4), (-30.0, 100.0, 7), (10.0, 11.0, 2)])
def test_one_axis_geodesic_is_the_in_plane_rotation_by_angle_fractions(a, b, n):
    path = rot.geodesic(rz(a), rz(b), n)
    expected = np.stack([rz(a + (b - a) * i / n) for i in range(n + 1)])
    assert path.shape == (n + 1, 3, 3)
    np.testing.assert_allclose(path, expected, atol=1e-7)


def test_geodesic_has_constant_speed_and_the_chord_energy():
    theta, n = np.radians(150.0), 6
    sol = rot.geodesic(np.eye(3), rz(150.0), n, return_result=True)
    steps = np.linalg.norm(np.diff(sol.path, axis=0), axis=(1, 2))
    np.testing.assert_allclose(steps, steps[0], rtol=1e-6)
    # f = n · n ||Rz(θ/n) − I||² = 4 n² (1 − cos(θ/n))
    assert float(sol.energy) == pytest.approx(4 * n**2 * (1 - np.cos(theta / n)), rel=1e-6)
    assert sol.orthogonality_error < 1e-3
    assert sol.iterations >= 1 and sol.time > 0
    assert all(r.status == "converged" for r in sol.results)


@pytest.mark.parametrize("seed, angle, n", [(0, 170.0, 3), (1, 120.0, 9), (2, 45.0, 16)])
def test_geodesic_matches_scipy_slerp(seed, angle, n):
    rng = np.random.default_rng(seed)
    Ga = Rotation.random(random_state=rng).as_matrix()
    axis = rng.standard_normal(3)
    Gb = Ga @ Rotation.from_rotvec(np.radians(angle) * axis / np.linalg.norm(axis)).as_matrix()
    path = rot.geodesic(Ga, Gb, n)
    assert deg(geodesic_angle(path, slerp(Ga, Gb, np.arange(n + 1) / n))) < 1e-4
    np.testing.assert_allclose(path[0], Ga, atol=1e-12)
    np.testing.assert_allclose(path[-1], Gb, atol=1e-12)


def test_even_chords_project_onto_slerp_and_the_geodesic_starts_there():
    """The start: the polar rotations of the re-weighted chords are scipy's SLERP at t (no log/exp in singval's
    formula); from there 8 segments take 2 solves (the plain linear interpolant took 6 or more)."""
    from singval.apps.rotations.geodesic import even_chords
    from singval.rotations import project_to_rotations

    rng = np.random.default_rng(7)
    Ga, Gb = Rotation.random(2, random_state=rng).as_matrix()
    near = Ga @ Rotation.from_rotvec([1e-9, 0, 0]).as_matrix()
    t = np.linspace(0, 1, 9)
    C = even_chords(np.stack([Ga, Ga, Ga]), np.stack([Gb, near, Ga]), t)
    assert deg(geodesic_angle(project_to_rotations(C[0]), slerp(Ga, Gb, t))) < 1e-9
    assert deg(geodesic_angle(project_to_rotations(C[1]), slerp(Ga, near, t))) < 1e-9  # θ ~ 0: s = t
    np.testing.assert_allclose(C[2], np.broadcast_to(Ga, (9, 3, 3)), atol=1e-12)
    sol = rot.geodesic(Ga, Gb, 8, return_result=True)
    assert sol.iterations <= 2 and deg(geodesic_angle(sol.path, slerp(Ga, Gb, t))) < 1e-4


def test_the_solve_not_the_start_makes_the_geodesic(monkeypatch):
    """From the plain linear interpolant (s = t, what the start replaced) the re-anchoring still reaches SLERP."""
    import sys

    geo = sys.modules["singval.apps.rotations.geodesic"]  # the module (the package's `geodesic` is the function)
    monkeypatch.setattr(geo, "even_chords", lambda A, B, t: (1 - np.asarray(t)[None, :, None, None]) * A[:, None]
                        + np.asarray(t)[None, :, None, None] * B[:, None])
    rng = np.random.default_rng(8)
    Ga, Gb = Rotation.random(2, random_state=rng).as_matrix()
    sol = rot.geodesic(Ga, Gb, 8, return_result=True)
    assert sol.iterations > 2 and deg(geodesic_angle(sol.path, slerp(Ga, Gb, np.linspace(0, 1, 9)))) < 1e-4


def test_batched_geodesics_joint_equals_loop_and_broadcasts():
    rng = np.random.default_rng(3)
    Gb = Rotation.random(3, random_state=rng).as_matrix()
    joint = rot.geodesic(np.eye(3), Gb, 4, batch="joint", return_result=True)
    loop = rot.geodesic(np.eye(3), Gb, 4, batch="loop", return_result=True)
    assert joint.path.shape == (3, 5, 3, 3) and len(joint.results) == 1 and len(loop.results) == 3
    np.testing.assert_allclose(joint.path, loop.path, atol=1e-6)
    for b in range(3):
        assert deg(geodesic_angle(joint.path[b], slerp(np.eye(3), Gb[b], np.arange(5) / 4))) < 1e-4


def test_single_segment_and_rotation_objects():
    G = Rotation.from_rotvec([0.2, 0.3, -0.4])
    out = rot.geodesic(Rotation.identity(), G, 1)
    assert isinstance(out, Rotation) and len(out) == 2
    np.testing.assert_allclose(out.as_matrix()[1], G.as_matrix(), atol=1e-12)
    out = rot.geodesic(Rotation.identity(), G, 3)
    assert isinstance(out, Rotation) and len(out) == 4


# ----------------------------------------------------------------------------------- Karcher
def test_karcher_mean_matches_the_riemannian_mean_and_converges_with_n_links():
    R = cluster(4, 25.0, seed=4)
    w = np.array([0.1, 0.2, 0.3, 0.4])
    ref = riemannian_mean(R, w)
    errs = {n: deg(geodesic_angle(rot.karcher_mean(R, w, n_links=n), ref)) for n in (2, 5)}
    assert errs[5] < 1e-2
    assert errs[5] < errs[2]


@pytest.mark.parametrize("n_links", [2, 5])
def test_karcher_mean_minimises_the_discrete_chain_energy(n_links):
    """The solve itself, to solver accuracy: the minimiser of Σ w_j sin²(d_j / 2n) by gradient descent."""
    R = cluster(3, 70.0, seed=5)
    w = np.array([0.5, 0.3, 0.2])
    sol = rot.karcher_mean(R, w, n_links=n_links, return_result=True)
    assert deg(geodesic_angle(sol.mean, riemannian_mean(R, w, n_links=n_links))) < 1e-3
    # the chains are discrete geodesics to the mean: chain energy = 4 n² (1 − cos(d/n)) with d = dist(R^j, mean)
    d = geodesic_angle(R, sol.mean)
    np.testing.assert_allclose(rot.discrete_energy(sol.geodesics), 4 * n_links**2 * (1 - np.cos(d / n_links)),
                               rtol=1e-5)
    assert sol.energy == pytest.approx(float(w @ rot.discrete_energy(sol.geodesics)))
    assert sol.unique and sol.results["main"].status == "converged"
    assert set(sol.results) == {"centroid", "geodesics", "main"}


def test_one_link_karcher_mean_is_scipys_chordal_mean():
    R = cluster(5, 80.0, seed=6)
    w = np.array([1.0, 2.0, 3.0, 1.0, 0.5])
    chordal = Rotation.from_matrix(R).mean(weights=w).as_matrix()
    assert deg(geodesic_angle(rot.karcher_mean(R, w, n_links=1), chordal)) < 1e-6
    # ... which is not the Riemannian mean
    assert deg(geodesic_angle(chordal, riemannian_mean(R, w))) > 0.1


def test_weight_symmetry():
    R = cluster(3, 40.0, seed=7)
    w = np.array([0.2, 0.5, 0.3])
    m = rot.karcher_mean(R, w, n_links=3)
    perm = [2, 0, 1]
    assert deg(geodesic_angle(rot.karcher_mean(R[perm], w[perm], n_links=3), m)) < 1e-4
    assert deg(geodesic_angle(rot.karcher_mean(R, 10 * w, n_links=3), m)) < 1e-4  # weights are normalised
    # two rotations: equal weights give the geodesic midpoint; mirrored weights mirror the distances
    A, B = R[0], R[1]
    assert deg(geodesic_angle(rot.karcher_mean(np.stack([A, B]), n_links=4), slerp(A, B, [0.5])[0])) < 1e-4
    m1 = rot.karcher_mean(np.stack([A, B]), [0.7, 0.3], n_links=4)
    m2 = rot.karcher_mean(np.stack([A, B]), [0.3, 0.7], n_links=4)
    assert geodesic_angle(A, m1) == pytest.approx(geodesic_angle(B, m2), abs=1e-6)
    assert geodesic_angle(A, m1) + geodesic_angle(m1, B) == pytest.approx(geodesic_angle(A, B), abs=1e-6)


def test_identity_and_repeated_inputs():
    np.testing.assert_allclose(rot.karcher_mean(np.stack([np.eye(3)] * 3)), np.eye(3), atol=1e-6)
    G = Rotation.from_rotvec([0.5, -1.0, 2.0]).as_matrix()
    np.testing.assert_allclose(rot.karcher_mean(np.stack([G, G])), G, atol=1e-6)
    np.testing.assert_allclose(rot.karcher_mean(G[None]), G, atol=1e-12)
    # a zero weight removes that input
    sol = rot.karcher_mean(np.stack([G, np.eye(3)]), [1.0, 0.0], return_result=True)
    np.testing.assert_allclose(sol.mean, G, atol=1e-12)
    assert np.isnan(sol.geodesics[1]).all()


def test_rotation_objects_in_and_out():
    Rs = Rotation.from_matrix(cluster(3, 30.0, seed=8))
    out = rot.karcher_mean(Rs, n_links=2)
    assert isinstance(out, Rotation) and out.single
    np.testing.assert_allclose(out.as_matrix(), rot.karcher_mean(Rs.as_matrix(), n_links=2), atol=1e-9)


def test_warns_when_no_ball_of_diameter_pi_holds_the_inputs():
    R = Rotation.from_euler("x", [[0.0], [125.0], [245.0]], degrees=True).as_matrix()
    with pytest.warns(RuntimeWarning, match="may not be unique"):
        sol = rot.karcher_mean(R, n_links=1, return_result=True)
    assert not sol.unique and sol.radius >= np.pi / 2
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        rot.karcher_mean(cluster(3, 60.0, seed=9), n_links=1)


def test_bad_inputs_name_the_offending_index():
    R = cluster(4, 30.0, seed=10)
    flip = R.copy()
    flip[2] = -flip[2]  # det = -1
    with pytest.raises(ParameterValueError, match=r"rotations\[2\].*det = -1"):
        rot.karcher_mean(flip)
    scaled = R.copy()
    scaled[1] *= 1.01  # not orthogonal
    with pytest.raises(ParameterValueError, match=r"rotations\[1\] is not a rotation"):
        rot.karcher_mean(scaled)
    with pytest.raises(ParameterValueError, match=r"Gb\[1\]"):
        rot.geodesic(np.eye(3), np.stack([np.eye(3), 2 * np.eye(3)]), 3)
    nan = R.copy()
    nan[3, 0, 0] = np.nan
    with pytest.raises(ParameterValueError, match=r"rotations\[3\]"):
        rot.karcher_mean(nan)
    with pytest.raises(ShapeError):
        rot.karcher_mean(np.zeros((4, 2, 2)))
    with pytest.raises(ShapeError, match="weights"):
        rot.karcher_mean(R, weights=[1, 2])
    with pytest.raises(ParameterValueError, match=r"weights\[1\]"):
        rot.karcher_mean(R, weights=[1, -1, 1, 1])
    with pytest.raises(ShapeError, match="n_links"):
        rot.karcher_mean(R, n_links=0)
    with pytest.raises(ShapeError, match="n_segments"):
        rot.geodesic(np.eye(3), R[0], 0)
    with pytest.raises(ShapeError, match="corners"):
        rot.explore(R[:3], (3, 3))


# ----------------------------------------------------------------------------------- explore
def test_explore_grid_borders_are_geodesics_and_alexas_are_not():
    C = Rotation.from_euler("xyz", [[0, 0, 0], [0, 0, 80], [70, 0, 0], [60, 10, 70]], degrees=True).as_matrix()
    res = rot.explore(C, (3, 4), n_links=3, return_result=True)
    assert res.ours.shape == res.alexa.shape == (3, 4, 3, 3) and res.weights.shape == (3, 4, 4)
    np.testing.assert_allclose(res.ours[[0, 0, -1, -1], [0, -1, 0, -1]], C, atol=1e-12)
    np.testing.assert_allclose(res.weights.sum(-1), 1.0)
    # ours: every border entry lies on the geodesic between its corners (close to, not at, SLERP(u))
    assert res.max_border("ours", "curve") < 1e-4
    assert res.max_border("ours", "slerp") < 1.0
    # Alexa: exact where the border starts at the identity corner (one log is zero), off elsewhere
    assert res.border_alexa["top"].curve_deg < 1e-8 and res.border_alexa["left"].curve_deg < 1e-8
    assert res.border_alexa["bottom"].curve_deg > 0.5 and res.border_alexa["right"].curve_deg > 0.5
    # an interior cell is the weighted Karcher mean of the four corners (independent of the warm start)
    m = rot.karcher_mean(C, res.weights[1, 2], n_links=3)
    assert deg(geodesic_angle(res.ours[1, 2], m)) < 1e-4
    grid = rot.explore(C, (2, 3), n_links=2)
    assert grid.shape == (2, 3, 3, 3)


def test_alexa_mean_is_log_linear():
    A = rz(20.0)
    B = rz(100.0)
    np.testing.assert_allclose(rot.alexa_mean(np.stack([A, B]), [0.25, 0.75]), rz(80.0), atol=1e-12)
    W = rot.bilinear_weights((2, 2))
    np.testing.assert_allclose(W[[0, 0, 1, 1], [0, 1, 0, 1]], np.eye(4))
