"""Non-rigid ICP app (paper §6.2) on small meshes: embedding, closest points, rigid alignment, bsi-ICP, bad input."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from singval.apps.nonrigid_icp import (
    CorrespondenceOptions,
    closest_kernel,
    correspondence_error,
    embed,
    enclosing_mesh,
    find_correspondences,
    heat_kernel_signature,
    isometric_distortion,
    kabsch,
    load_source,
    make_pair,
    register_surfaces,
    rigid_align,
)
from singval.apps.nonrigid_icp.correspondence import fit_blocks
from singval.apps.nonrigid_icp.fit import FitTerm, block_sqrt
from singval.apps.nonrigid_icp.geometry import ClosestPointIndex, bbox_diagonal, closest_points
from singval.apps.nonrigid_icp.loops import k_schedule, lambda_schedule
from singval.errors import BoundError, MeshError, SingvalError
from singval.maps import SimplicialMap
from singval.mesh import validate


@pytest.fixture(scope="module")
def bone():
    return load_source("bone", faces=600)


@pytest.fixture(scope="module")
def bent_pair():
    return make_pair("bone", "bend", seed=0, faces=600, strength=0.6, noise=0.001, missing=0.0,
                     rotation_deg=10.0)


def tetra_surface():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


# ------------------------------------------------------------------ geometry


@pytest.mark.parametrize("kernel", [False, pytest.param(True, marks=pytest.mark.skipif(
    not closest_kernel.AVAILABLE, reason="numba not installed"))])
def test_closest_points_match_brute_force(kernel):
    rng = np.random.default_rng(1)
    V, F = load_source("sphere")
    P = rng.normal(size=(200, 3)) * 0.4
    cp_ = ClosestPointIndex(V, F).query(P, kernel=kernel)
    # brute force over every triangle with the same exact projection
    from singval.apps.nonrigid_icp.geometry import _project_triangles

    q = np.repeat(P, len(F), axis=0)
    tri = np.tile(V[F], (len(P), 1, 1))
    pts, _ = _project_triangles(q, tri[:, 0], tri[:, 1], tri[:, 2])
    d = np.linalg.norm(pts - q, axis=1).reshape(len(P), len(F)).min(axis=1)
    np.testing.assert_allclose(cp_.distance, d, atol=1e-12)
    rec = np.einsum("qk,qkd->qd", cp_.bary, V[F[cp_.faces]])
    np.testing.assert_allclose(rec, cp_.points, atol=1e-12)
    assert np.all(cp_.bary >= -1e-12) and np.allclose(cp_.bary.sum(axis=1), 1)
    np.testing.assert_allclose(closest_points(P, V, F).points, cp_.points, atol=1e-12)  # the default path


@pytest.mark.parametrize("resolution", [6, 10])
def test_embedding_reproduces_the_source_at_the_rest_map(bone, resolution):
    V, F = bone
    M = enclosing_mesh(V, F, method="voxel", resolution=resolution)
    validate(M.V, M.T)  # positively oriented, non-degenerate
    emb = embed(M.V, M.T, V)
    assert emb.outside == 0
    np.testing.assert_allclose(emb.apply(M.V), V, atol=1e-12)
    assert np.all(emb.bary >= -1e-9)
    # the Kronecker operator acts on x = U.ravel()
    np.testing.assert_allclose(emb.operator() @ M.V.ravel(), V.ravel(), atol=1e-12)


def test_embedding_extrapolates_points_outside_exactly():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    T = np.array([[0, 1, 2, 3]])
    P = np.array([[0.2, 0.2, 0.2], [1.0, 1.0, 1.0]])
    emb = embed(V, T, P)
    assert emb.outside == 1
    np.testing.assert_allclose(emb.apply(V), P, atol=1e-12)


# ------------------------------------------------------------------ rigid


def test_kabsch_recovers_a_similarity_exactly():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(30, 3))
    R = Rotation.from_rotvec([0.3, -1.2, 0.5]).as_matrix()
    Q = 1.7 * P @ R.T + [1.0, 2.0, -3.0]
    X = kabsch(P, Q, scale=True)
    np.testing.assert_allclose(X.R, R, atol=1e-12)
    assert X.scale == pytest.approx(1.7)
    np.testing.assert_allclose(X.apply(P), Q, atol=1e-12)


def test_rigid_alignment_recovers_a_rigid_motion_target(bone):
    V, F = bone
    R = Rotation.from_rotvec(np.radians(35.0) * np.array([1.0, 2.0, -1.0]) / np.sqrt(6)).as_matrix()
    t = np.array([0.2, -0.1, 0.15])
    X = rigid_align(V, F, V @ R.T + t, F)
    err = correspondence_error(X.apply(V), V @ R.T + t) / bbox_diagonal(V)
    assert err.max() < 1e-6
    np.testing.assert_allclose(X.R, R, atol=1e-6)


def test_rigid_alignment_of_a_resampled_noisy_rigid_copy(bone):
    V, F = bone
    pair = make_pair((V, F), "random", strength=0.0, seed=3, noise=0.001, missing=0.1, rotation_deg=30.0)
    X = rigid_align(*pair.source, *pair.target)
    err = correspondence_error(X.apply(V), pair.truth) / bbox_diagonal(V)
    assert err.mean() < 5e-3


# ------------------------------------------------------------------ fit term


@pytest.mark.parametrize("mode", ["point", "plane"])
def test_fit_term_tag_matches_the_cvxpy_expression(bent_pair, mode):
    V, F = bent_pair.source
    M = enclosing_mesh(V, F, resolution=6)
    emb = embed(M.V, M.T, V)
    fmap = SimplicialMap(M.V, M.T)
    opt = CorrespondenceOptions(mode=mode)
    fit = FitTerm(fmap, emb, isotropic=mode == "point")
    TV, TF = bent_pair.target
    corr = find_correspondences(V, F, TV, TF, opt)
    W, b = fit_blocks(V, F, TV, corr, opt)
    fit.update(W, b)
    rng = np.random.default_rng(0)
    x = M.V.ravel() + 0.01 * rng.normal(size=M.V.size)
    fmap.x.value = x
    assert float(fit.expr.value) == pytest.approx(fit.value(x), rel=1e-9)
    # xᵀHx − 2bᵀp + ||r||², i.e. the per-vertex blocks
    P = emb.apply(x.reshape(-1, 3))
    direct = np.einsum("pi,pij,pj->", P, W, P) - 2 * np.sum(b * P) + float(np.sum(fit.r.value ** 2))
    assert fit.value(x) == pytest.approx(direct, rel=1e-9)
    sep = fit.H.tocoo()
    assert (mode == "point") == bool(np.all(sep.row % 3 == sep.col % 3))


def test_block_sqrt_handles_singular_blocks():
    n = np.array([0.0, 0.6, 0.8])
    W = np.stack([np.outer(n, n), np.zeros((3, 3)), np.eye(3) * 2.0])
    b = np.stack([2.0 * n, np.zeros(3), [1.0, 2.0, 3.0]])
    G, r = block_sqrt(W, b)
    p = np.array([0.3, -0.2, 0.5])
    for v in range(3):
        lhs = np.sum((G[v] @ p - r[v]) ** 2)
        rhs = p @ W[v] @ p - 2 * b[v] @ p + r[v] @ r[v]
        assert lhs == pytest.approx(rhs, abs=1e-12)


def test_lumped_backward_term_majorises_the_exact_one(bent_pair):
    """The backward fit written per source vertex has the exact value and gradient at the current map
    and lies above the exact backward energy elsewhere (a majorise-minimise step)."""
    V, F = bent_pair.source
    TV, TF = bent_pair.target
    opt = CorrespondenceOptions(mode="point", target_share=0.999999)
    corr = find_correspondences(V, F, TV, TF, opt)
    corr.forward_weight[:] = 0.0
    W, b = fit_blocks(V, F, TV, corr, opt)
    bw, w = corr.backward, corr.backward_weight

    def exact(P):
        q = np.einsum("qk,qkd->qd", bw.bary, P[F[bw.faces]])
        return float(np.sum(w * np.sum((TV - q) ** 2, axis=1)))

    def lumped(P):
        return float(np.einsum("pi,pij,pj->", P, W, P) - 2 * np.sum(b * P))

    const = exact(V) - lumped(V)
    rng = np.random.default_rng(2)
    for _ in range(5):
        P = V + 0.02 * rng.normal(size=V.shape)
        assert lumped(P) + const >= exact(P) - 1e-12


# ------------------------------------------------------------------ loops


def test_schedules():
    assert k_schedule(5, 0.1, 1.3) == pytest.approx([1.1, 1.2, 1.3, 1.3, 1.3])
    assert lambda_schedule(4, 1.0, 0.2, 2.0) == pytest.approx([1.0, 0.5, 0.25, 0.2])


@pytest.mark.parametrize("solver", ["SINGVAL_ADMM", "CLARABEL"])
def test_bsi_icp_on_a_small_bent_pair_is_certified_and_fits_better(bent_pair, solver):
    res = register_surfaces(bent_pair.source, bent_pair.target, method="bsi", k_max=1.2, delta=0.1,
                            n_iterations=4, inner_iterations=1, resolution=6, solver=solver, rigid="identity")
    assert res.map.solver == solver
    assert res.certified and res.map.status == "certified"
    assert res.distortion.max <= 1.2 * (1 + 1e-4)
    assert res.distortion.flips == 0
    A_cert = res.map.certificate
    assert A_cert.flips == 0
    fits = [h["fit_rms"] for h in res.history]
    assert fits[-1] < 0.8 * fits[0]
    assert all(b <= a * (1 + 0.02) for a, b in zip(fits, fits[1:], strict=False))
    assert [h["k"] for h in res.history] == pytest.approx([1.0, 1.1, 1.2, 1.2, 1.2])
    # the deformed source is the embedding of the volumetric map
    np.testing.assert_allclose(res.deformed, res.embedding.apply(res.map.U), atol=1e-12)
    assert len(res.sequence) == len(res.history) == len(res.map_sequence)
    d = isometric_distortion(res.map.V, res.map.T, res.map.U)
    assert d.max == pytest.approx(res.distortion.max)


def test_baseline_runs_with_the_same_settings_and_reports_its_distortion(bent_pair):
    res = register_surfaces(bent_pair.source, bent_pair.target, method="baseline", k_max=1.2, delta=0.1,
                            n_iterations=4, inner_iterations=1, resolution=6, rigid="identity")
    assert [h.get("lambda_r") for h in res.history[1:]] == pytest.approx([1.0, 0.5, 0.25, 0.125])
    assert res.history[-1]["fit_rms"] < res.history[0]["fit_rms"]
    assert np.isfinite(res.distortion.max) and res.distortion.flips >= 0
    assert res.map.status in ("certified", "bound_violated")


def test_heat_kernel_signature_is_rotation_invariant(bone):
    V, F = bone
    h1, t = heat_kernel_signature(V, F, n_eigen=20, n_times=4)
    R = Rotation.from_rotvec([0.4, 0.1, -0.7]).as_matrix()
    h2, _ = heat_kernel_signature(V @ R.T + 1.0, F, n_eigen=20, times=t)
    assert h1.shape == (len(V), 4)
    np.testing.assert_allclose(h1, h2, atol=1e-6)


def test_amberg_comparison_runs_or_skips(bent_pair):
    pytest.importorskip("trimesh")
    pytest.importorskip("rtree")
    res = register_surfaces(bent_pair.source, bent_pair.target, method="amberg", resolution=6, rigid="identity",
                            amberg_steps=[[0.02, 0.0, 0.5, 3], [0.01, 0.0, 0.0, 3]])
    assert res.deformed.shape == bent_pair.source[0].shape
    assert np.isfinite(res.history[-1]["fit_rms"])


# ------------------------------------------------------------------ bad input


def test_bad_inputs_raise_clear_errors(bone):
    V, F = bone
    with pytest.raises(MeshError, match="target surface is empty"):
        register_surfaces((V, F), (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)))
    line = np.column_stack([np.linspace(0, 1, 5), np.zeros(5), np.zeros(5)])
    with pytest.raises(MeshError, match="degenerate"):
        register_surfaces((V, F), (line, np.array([[0, 1, 2], [2, 3, 4]])))
    with pytest.raises(SingvalError, match="sizes differ by a factor"):
        register_surfaces((V, F), (V * 50.0, F))
    with pytest.raises(BoundError, match="k_max"):
        register_surfaces((V, F), (V, F), k_max=0.9)
    with pytest.raises(BoundError, match="delta"):
        register_surfaces((V, F), (V, F), delta=0.0)
    with pytest.raises(SingvalError, match="Unknown method"):
        register_surfaces((V, F), (V, F), method="rigid")
    with pytest.raises(MeshError, match="non-finite"):
        register_surfaces((V, F), (np.full((4, 3), np.nan), np.array([[0, 1, 2]])))
    TV, TF = tetra_surface()
    nonmanifold_F = np.vstack([TF, [[0, 1, 4]]])
    nonmanifold_V = np.vstack([TV, [[0.5, -1.0, 0.2]]])
    with pytest.raises(MeshError, match="non-manifold"):
        register_surfaces((nonmanifold_V, nonmanifold_F), (TV, TF))


def test_rescale_handles_a_uniformly_scaled_target(bone):
    V, F = bone
    res = register_surfaces((V, F), (3.5 * V + 1.0, F), rescale=True, method="baseline", n_iterations=2,
                            inner_iterations=1, resolution=6)
    assert res.rigid.scale == pytest.approx(3.5, rel=1e-3)
    err = correspondence_error(res.deformed, 3.5 * V + 1.0) / bbox_diagonal(3.5 * V)
    assert err.max() < 1e-3


def test_correspondence_options_are_checked():
    with pytest.raises(SingvalError, match="mode"):
        CorrespondenceOptions(mode="normal").check()
    with pytest.raises(SingvalError, match="reject_angle"):
        CorrespondenceOptions(reject_angle=-5).check()


def test_registration_pictures(tmp_path, bent_pair):
    from singval.viz import rendering_available

    ok, detail = rendering_available()
    if not ok:
        pytest.skip(f"no off-screen rendering: {detail}")
    res = register_surfaces(bent_pair.source, bent_pair.target, method="baseline", n_iterations=2,
                            inner_iterations=1, resolution=6, rigid="identity")
    p1 = res.render(tmp_path / "triplet.png", window_size=(900, 260))
    p2 = res.render_sequence(tmp_path / "strip.png", steps=3, window_size=(900, 260))
    assert p1.stat().st_size > 1000 and p2.stat().st_size > 1000
    from singval.apps.nonrigid_icp.figures import plot_distortion_summary

    rows = [{"pair": "a", "method": "bsi", "max_distortion": 1.5, "mean_distortion": 1.2, "flips": 0, "k_max": 1.5},
            {"pair": "a", "method": "baseline", "max_distortion": 3.0, "mean_distortion": 1.4, "flips": 2}]
    assert plot_distortion_summary(rows, tmp_path / "fig6.png").stat().st_size > 1000


def test_open_source_needs_the_voxel_enclosure(bone):
    V, F = bone
    with pytest.raises(MeshError, match="open"):
        register_surfaces((V, F[1:]), (V, F), enclosing="offset")
    res = register_surfaces((V, F[1:]), (V, F), method="baseline", n_iterations=1, inner_iterations=1,
                            resolution=6, rigid="none")
    assert res.embedding.outside == 0


def test_given_features_weight_the_pairs(bent_pair):
    (SV, SF), (TV, TF) = bent_pair.source, bent_pair.target
    res = register_surfaces((SV, SF), (TV, TF), method="baseline", n_iterations=2, inner_iterations=1,
                            resolution=6, features=(SV[:, :1], TV[:, :1]), rigid="identity")
    assert res.params["features"] == "given"
    with pytest.raises(SingvalError, match="features"):
        register_surfaces((SV, SF), (TV, TF), features=(SV[:5], TV))
    opt = CorrespondenceOptions()
    plain = find_correspondences(SV, SF, TV, TF, opt)
    weighted = find_correspondences(SV, SF, TV, TF, opt, source_features=SV[:, :1] + 0.05,
                                    target_features=TV[:, :1])
    assert np.isclose(weighted.forward_weight.sum() + weighted.backward_weight.sum(), 1.0)
    assert not np.allclose(plain.forward_weight, weighted.forward_weight)


def test_bsi_icp_lets_the_admm_margin_widen_and_no_other_solver_sees_it():
    from singval.apps.nonrigid_icp.loops import ICP_ADMM_MARGIN_MAX, _admm_options
    from singval.solvers.admm.options import AdmmOptions

    assert AdmmOptions().margin_max == 0.0  # elsewhere the margin never widens by default
    assert _admm_options("SINGVAL_ADMM", None) == {"margin_max": ICP_ADMM_MARGIN_MAX}
    assert _admm_options("singval_admm", {"margin_max": 0.0, "rho": 2.0}) == {"margin_max": 0.0, "rho": 2.0}
    assert _admm_options("CLARABEL", None) is None and _admm_options("SCS", {"eps": 1}) == {"eps": 1}
