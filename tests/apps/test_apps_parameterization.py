"""Volumetric parameterisation onto a cube (paper §6.1, Table 1) on a small sphere: boundary on its faces,
corners at the corners, f_our <= f_init with a certified bound, and the bad-input errors."""

import sys
from pathlib import Path

import numpy as np
import pytest

from singval.apps.parameterization import (
    FACE_NAMES,
    SAMPLES,
    build_cube_boundary,
    load_source,
    parameterize,
    prepare,
    sphere_to_cube,
    spherical_embedding,
)
from singval.apps.parameterization.cube import face_masks, face_normals
from singval.apps.parameterization.refine import (
    restar_seam_edges,
    split_edges,
    split_faces,
)
from singval.apps.parameterization.sphere import flipped_on_sphere
from singval.errors import BoundError, InfeasibleError, MeshError
from singval.mesh import boundary_faces, cube, element_differentials, signed_volumes

pv = pytest.importorskip("pyvista")
pytest.importorskip("pytetwild")

K = 8.0  # a 1.1k-tet ball needs about this much at the cube's corners (measured: k = 6 is infeasible)
EDGE = 0.2


def _polydata_arrays(poly):
    poly = poly.triangulate().clean()
    return np.asarray(poly.points, dtype=float), poly.faces.reshape(-1, 4)[:, 1:].astype(np.int64)


#: fTetWild's mesh of the ball at EDGE, recorded once (tests/apps/data/ball_tets.npz, 778 tets). fTetWild is not
#: deterministic, even single-threaded: its meshes of this ball range over ~590-810 tets from run to run, and
#: some of them need k > K at the cube's corners, which made the map tests fail at random.
BALL_TETS = Path(__file__).resolve().parent / "data" / "ball_tets.npz"


@pytest.fixture(scope="module")
def ball_surface():
    return _polydata_arrays(pv.Sphere(theta_resolution=10, phi_resolution=10))


@pytest.fixture(scope="module")
def cache(tmp_path_factory, ball_surface):
    """A tet cache whose entry for the ball is the recorded mesh; other surfaces still go through fTetWild."""
    d = str(tmp_path_factory.mktemp("tets"))
    tw = sys.modules["singval.mesh.tetrahedralize"]
    with np.load(BALL_TETS) as z:
        recorded = (z["V"].astype(np.float64), z["T"].astype(np.int64))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(tw, "tetrahedralize", lambda V, F, **kw: recorded)
        prepare(ball_surface, edge_length_fac=EDGE, cache_dir=d)  # writes the cache entry under its real key
    return d


@pytest.fixture(scope="module")
def prepared(ball_surface, cache):
    return prepare(ball_surface, edge_length_fac=EDGE, cache_dir=cache)


@pytest.fixture(scope="module")
def result(ball_surface, cache):
    return parameterize(ball_surface, edge_length_fac=EDGE, k=K, solver="SINGVAL_ADMM", cache_dir=cache)


# ------------------------------------------------------------------------------ the map

def test_boundary_vertices_end_on_their_faces_and_corners_at_corners(result, prepared):
    cb = prepared.boundary
    assert np.array_equal(prepared.V, result.V) and np.array_equal(prepared.T, result.T)  # same refined mesh
    U = result.U
    for f in range(6):
        v = np.flatnonzero(cb.mask >> f & 1)
        assert v.size > 0, FACE_NAMES[f]
        np.testing.assert_allclose(U[v, f // 2], 0.5 if f % 2 == 0 else -0.5, atol=1e-9)
    corners = U[cb.corners]
    np.testing.assert_allclose(np.abs(corners), 0.5, atol=1e-9)
    assert len({tuple(np.sign(c).astype(int)) for c in corners}) == 8
    b = np.flatnonzero(cb.mask)
    assert np.abs(U[b]).max() <= 0.5 + 1e-6  # free coordinates stay inside their squares
    F = cb.faces
    nrm = np.cross(U[F[:, 1]] - U[F[:, 0]], U[F[:, 2]] - U[F[:, 0]])
    assert np.all(np.einsum("ij,ij->i", nrm, face_normals()[cb.labels]) > 0)  # no boundary fold


def test_dirichlet_energy_decreases_under_a_certified_bound(result):
    e = result.extra
    assert result.status == "certified"
    assert e["f_our"] <= e["f_init"]
    A = element_differentials(result.V, result.T, result.U)
    s = np.linalg.svd(A, compute_uv=False)
    assert np.max(s[:, 0] / s[:, -1]) <= K * (1 + 1e-4)
    assert np.all(np.linalg.det(A) > 0)
    assert e["flips"] == 0 and e["k"] == K
    vol = np.abs(signed_volumes(result.V, result.T))
    vol /= vol.sum()
    assert np.sum(vol * result.per_element["dirichlet"]) == pytest.approx(e["f_our"], rel=1e-10)
    assert result.objective == pytest.approx(e["f_our"])
    assert e["iterations"] >= 1 and set(e["timing"]) >= {"init", "dirichlet"}


def test_rest_mesh_is_normalised_to_unit_volume(prepared):
    vol = signed_volumes(prepared.V, prepared.T)
    assert np.all(vol > 0)
    assert vol.sum() == pytest.approx(1.0, rel=1e-9)


# ------------------------------------------------------------------------------ pieces

def test_sphere_to_cube_lands_on_the_cube_surface_and_masks_edges_and_corners():
    rng = np.random.default_rng(0)
    S = rng.normal(size=(200, 3))
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    P = sphere_to_cube(S)
    np.testing.assert_allclose(np.abs(P).max(axis=1), 0.5)
    special = np.array([[1, 1, 0], [1, -1, 1], [0, 0, -1.0]])
    m = face_masks(special / np.linalg.norm(special, axis=1, keepdims=True))
    assert [bin(x).count("1") for x in m] == [2, 3, 1]
    np.testing.assert_allclose(sphere_to_cube(special / np.linalg.norm(special, axis=1, keepdims=True)),
                               [[0.5, 0.5, 0.0], [0.5, -0.5, 0.5], [0.0, 0.0, -0.5]], atol=1e-12)


def test_spherical_embedding_of_a_sphere_is_an_embedding(ball_surface):
    V, F = ball_surface
    c = V[F].mean(axis=1)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    if np.sum(np.einsum("ij,ij->i", n, c) < 0) > len(F) / 2:
        F = F[:, ::-1].copy()
    S, info = spherical_embedding(V, F)
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0)
    assert flipped_on_sphere(S, F) == 0 and info["area_spread"] < 3


def test_refinements_keep_every_tet_positive():
    mesh = cube(3)
    V, T = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.elements)
    vol0 = signed_volumes(V, T).sum()
    V1, T1 = split_edges(V, T, T[:1, :2], np.array([0.3]))
    V2, T2 = split_faces(V1, T1, T1[:1, 1:])
    V3, T3, n = restar_seam_edges(V2, T2, T2[:1, :2])
    for VV, TT in ((V1, T1), (V2, T2), (V3, T3)):
        vol = signed_volumes(VV, TT)
        assert np.all(vol > 0)
        assert vol.sum() == pytest.approx(vol0)


def test_cube_layout_puts_every_boundary_triangle_in_one_face(prepared):
    cb = prepared.boundary
    F = cb.faces
    common = cb.mask[F[:, 0]] & cb.mask[F[:, 1]] & cb.mask[F[:, 2]]
    assert np.all(common == (1 << cb.labels))
    assert cb.corners.size == 8 and cb.stats["n_edge_vertices"] > 0


# ------------------------------------------------------------------------------ bad input

def test_open_surface_names_its_boundary_edges(ball_surface, cache):
    V, F = ball_surface
    with pytest.raises(MeshError, match=r"not closed: \d+ boundary edges"):
        prepare((V, F[3:]), edge_length_fac=EDGE, cache_dir=cache)


def test_torus_names_its_genus(cache):
    V, F = _polydata_arrays(pv.ParametricTorus(u_res=20, v_res=20, w_res=20))
    with pytest.raises(MeshError, match="genus 1"):
        prepare((V, F), edge_length_fac=EDGE, cache_dir=cache)


def test_two_components_are_refused(ball_surface, cache):
    V, F = ball_surface
    with pytest.raises(MeshError, match="2 connected components"):
        prepare((np.vstack([V, V + 3.0]), np.vstack([F, F + len(V)])), edge_length_fac=EDGE, cache_dir=cache)


def test_flat_surface_fails_tetrahedralisation_clearly(cache):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    with pytest.raises(MeshError, match="tetrahedralisation failed"):
        prepare((V, np.array([[0, 1, 2], [0, 2, 1]])), edge_length_fac=EDGE, cache_dir=cache)


def test_k_too_small_raises_infeasible_with_the_slack(ball_surface, cache):
    with pytest.raises(InfeasibleError, match=r"distortion <= 1\.5") as info:
        parameterize(ball_surface, edge_length_fac=EDGE, k=1.5, solver="SINGVAL_ADMM", phase1_max_iters=3,
                     cache_dir=cache)
    assert info.value.slack is not None and info.value.slack > 0


@pytest.mark.parametrize("k", [1.0, 0.5, float("nan")])
def test_k_must_exceed_one(ball_surface, k):
    with pytest.raises(BoundError):
        parameterize(ball_surface, k=k)


def test_unknown_sample_lists_the_known_ones():
    with pytest.raises(MeshError, match="cow"):
        load_source("no-such-sample")


def test_named_samples_ship_in_installed_wheels():
    pytest.importorskip("pymeshlab")
    src = load_source("bone")
    assert src.F.shape[1] == 3 and "pymeshlab" in src.origin
    assert set(SAMPLES) >= {"cow", "bone", "bunny", "sphere"}


def test_build_cube_boundary_rejects_a_folded_sphere_image(prepared):
    V, T = prepared.V, prepared.T
    S = np.zeros_like(V)
    b = np.unique(boundary_faces(T))
    S[b] = [0.0, 0.0, 1.0]  # everything at one point: no cube layout
    with pytest.raises((MeshError, np.linalg.LinAlgError)):
        build_cube_boundary(V, T, S)


# ------------------------------------------------------------------------------ phase-I through a ladder of bounds

def _stretched(dist):
    """Differentials diag(d, 1, 1): conformal distortion d (negative d: flipped)."""
    return np.stack([np.diag([d, 1.0, 1.0]) for d in dist])


def test_k_ladder_steps_down_to_k_by_at_most_the_ratio():
    from singval.apps.parameterization.repair import k_ladder

    lad = k_ladder(_stretched([1.0, 3.0, 500.0]), 5.0, ratio=2.5, top=200.0)
    assert lad[0] == pytest.approx(200.0) and lad[-1] == 5.0  # min(top, worst)
    steps = np.array(lad[:-1]) / np.array(lad[1:])
    assert np.all(steps > 1) and np.all(steps <= 2.5 + 1e-12)
    assert len(lad) == 1 + int(np.ceil(np.log(40) / np.log(2.5)))
    assert k_ladder(_stretched([1.0, 3.0, 50.0]), 5.0, ratio=2.5, top=200.0)[0] == pytest.approx(50.0)
    # a flipped tet meets no bound: start at top, however mild the others are
    assert k_ladder(_stretched([1.0, -2.0]), 5.0, ratio=2.5, top=200.0)[0] == pytest.approx(200.0)
    assert k_ladder(_stretched([1.0, 4.0]), 5.0) == [5.0]  # already within k
    assert k_ladder(_stretched([1.0, 11.0]), 5.0, ratio=2.5) == [5.0]  # one step is close enough
    assert k_ladder(_stretched([1.0, 500.0]), 5.0, ratio=1.0) == [5.0]  # no ladder asked for


def test_repair_through_a_ladder_meets_k_by_svd(prepared):
    from singval.apps.parameterization.repair import repair

    V, T = prepared.V, prepared.T
    verts, axes, vals = prepared.boundary.constraints()
    U0 = prepared.U_harmonic
    A0 = element_differentials(V, T, U0)
    assert np.any(np.linalg.det(A0) <= 0) or np.max(_distortion(A0)) > 2 * K  # the start needs real repair
    U, info = repair(V, T, U0, K, (verts, axes, vals), ladder_ratio=1.6, ladder_top=3 * K)
    assert len(info["ladder"]) > 2 and info["ladder"][-1] == K
    _assert_meets(prepared, U, K * (1 + 1e-6))


def _distortion(A):
    s = np.linalg.svd(A, compute_uv=False)
    return s[:, 0] / s[:, -1]


def _assert_meets(prepared, U, bound):
    """No flips, σmax/σmin <= bound by SVD, boundary vertices still on their cube faces."""
    A = element_differentials(prepared.V, prepared.T, U)
    assert np.all(np.linalg.det(A) > 0)
    assert np.max(_distortion(A)) <= bound
    verts, axes, vals = prepared.boundary.constraints()
    np.testing.assert_allclose(U[verts, axes], vals, atol=1e-7)


def test_repair_keeps_a_certified_phase1_point_when_the_main_solve_fails(prepared, monkeypatch):
    """Clarabel calling the main problem infeasible right after a phase-I that reached zero slack (seen on
    the bunny): the repair keeps phase-I's point when its SVD meets the bound."""
    from singval.apps.parameterization.repair import repair
    from singval.solvers.cvxpy_backend import CvxpySession
    from singval.solvers.direct import DirectSession

    def main_always_infeasible(real):
        def solve(self, phase1=False):
            info = real(self, phase1)
            if not phase1:
                info.status = "infeasible"
            return info
        return solve

    for cls in (CvxpySession, DirectSession):  # small regions go through DirectSession
        monkeypatch.setattr(cls, "solve", main_always_infeasible(cls.solve))
    V, T = prepared.V, prepared.T
    verts, axes, vals = prepared.boundary.constraints()
    U, info = repair(V, T, prepared.U_harmonic, K, (verts, axes, vals))
    assert info["rounds"] >= 1
    _assert_meets(prepared, U, K)


def _tunnelled_block():
    """A 4×4×4-cell block of tets with the centre column removed: its boundary has genus 1 (like fTetWild's
    cow, whose tail and leg nearly touch)."""
    V, T = cube(5)
    c = V[T].mean(axis=1)
    mid = (V.min(0) + V.max(0)) / 2
    keep = ~((np.abs(c[:, 0] - mid[0]) < 1.0) & (np.abs(c[:, 1] - mid[1]) < 1.0))
    from singval.mesh.validate import remove_unused_vertices

    V2, T2, _ = remove_unused_vertices(V, T[keep])
    return V2, T2


def test_a_tet_mesh_whose_boundary_changed_genus_is_replaced_by_another(ball_surface, tmp_path, monkeypatch):
    """fTetWild's first mesh has a tunnel the surface has not: the next attempt is taken (and both are cached)."""
    from singval.mesh import surface_info

    tw = sys.modules["singval.mesh.tetrahedralize"]
    bad = _tunnelled_block()
    assert surface_info(bad[0], boundary_faces(bad[1])).genus == 1
    with np.load(BALL_TETS) as z:
        good = (z["V"].astype(np.float64), z["T"].astype(np.int64))
    calls = []
    monkeypatch.setattr(tw, "tetrahedralize", lambda V, F, **kw: calls.append(kw) or (bad if len(calls) == 1 else good))
    prep = prepare(ball_surface, edge_length_fac=EDGE, cache_dir=str(tmp_path))
    assert prep.info["tet_attempts"] == 2 and len(calls) == 2
    assert surface_info(prep.V, boundary_faces(prep.T)).genus == 0
    assert len(list(tmp_path.glob("*.npz"))) == 2  # each attempt under its own cache key
    prep2 = prepare(ball_surface, edge_length_fac=EDGE, cache_dir=str(tmp_path))
    assert len(calls) == 2 and len(prep2.T) == len(prep.T)  # read back from the cache, same choice


def test_when_every_tet_mesh_changes_genus_the_error_says_what_was_tried(ball_surface, tmp_path, monkeypatch):
    tw = sys.modules["singval.mesh.tetrahedralize"]
    bad = _tunnelled_block()
    calls = []
    monkeypatch.setattr(tw, "tetrahedralize", lambda V, F, **kw: calls.append(kw) or bad)
    with pytest.raises(MeshError, match=r"genus 1.*every one of 4 fTetWild meshes was rejected.*epsilon x0\.5"):
        prepare(ball_surface, edge_length_fac=EDGE, cache_dir=str(tmp_path))
    assert len(calls) == 4
    assert calls[2]["epsilon"] == pytest.approx(0.5e-3) and calls[3]["edge_length_fac"] < EDGE


def test_frog_organ_samples_are_closed_genus0_surfaces():
    """An organ of pyvista's bundled frog segmentation: every edge in two triangles, one piece, and Euler
    characteristic V - E + F = 2 (counted here, not by singval.mesh)."""
    import scipy.sparse as sps
    from scipy.sparse.csgraph import connected_components

    src = load_source("frog-brain")
    assert "frog_tissues.vti" in src.origin and "label 2" in src.origin
    F = src.F
    E, counts = np.unique(np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0, return_counts=True)
    assert np.all(counts == 2)
    n = len(src.V)
    adj = sps.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    assert connected_components(adj, directed=False)[0] == 1
    assert n - len(E) + len(F) == 2
    ext = src.V.max(axis=0) - src.V.min(axis=0)
    assert np.all(ext > 10)  # physical units (voxel spacing 1, 1, 1.5): a frog brain of tens of voxels


def test_a_start_that_needs_phase1_at_k5_is_repaired_and_certified(ball_surface, cache, prepared):
    """k = 5 on the recorded ball: the starting map breaks the bound, so phase-I must repair it first. This k
    failed with the cube layout's former snap of 0.15 (phase-I stalled at total slack 0.050 after 572 s,
    measured); with LAYOUT_SNAP = 0.3 fewer slivers are cut at the cube's edges and it succeeds."""
    from singval.apps.parameterization.cube import LAYOUT_SNAP

    k = 5.0
    assert LAYOUT_SNAP == 0.3
    assert np.max(_distortion(element_differentials(prepared.V, prepared.T, prepared.U_harmonic))) > k
    res = parameterize(ball_surface, edge_length_fac=EDGE, k=k, solver="SINGVAL_ADMM", cache_dir=cache)
    e = res.extra
    assert e["phase1_solves"] >= 1 and res.status == "certified"
    A = element_differentials(res.V, res.T, res.U)
    assert np.all(np.linalg.det(A) > 0)
    assert np.max(_distortion(A)) <= k * (1 + 1e-4)
    assert e["f_our"] < e["f_init"]
    verts, axes, vals = prepared.boundary.constraints()
    np.testing.assert_allclose(res.U[verts, axes], vals, atol=1e-7)
