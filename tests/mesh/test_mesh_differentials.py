"""Differential operator (paper eq. 13) and element volumes, against independent formulas."""

import math

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from singval.errors import MeshError
from singval.mesh import (
    bar,
    barycentric_gradients,
    cube,
    differential_operator,
    element_differentials,
    element_volumes,
    rectangle,
    signed_volumes,
)


def perturbed(mesh, scale=0.2, seed=0):
    """Grid mesh with randomly moved vertices (still positively oriented for scale < ~0.25)."""
    V, T = mesh
    rng = np.random.default_rng(seed)
    return V + scale * rng.uniform(-1, 1, V.shape), np.array(T)


MESHES = {
    "tets": lambda: perturbed(bar(5, 4, 3)),
    "triangles": lambda: perturbed(rectangle(6, 5)),
}


def apply(D, U, m, d):
    return (D @ U.ravel()).reshape(m, d, d)


@pytest.mark.parametrize("kind", MESHES)
def test_rest_positions_give_identity(kind):
    V, T = MESHES[kind]()
    m, d = len(T), V.shape[1]
    D = differential_operator(V, T)
    assert D.shape == (m * d * d, len(V) * d)
    A = apply(D, V, m, d)
    np.testing.assert_allclose(A, np.broadcast_to(np.eye(d), (m, d, d)), atol=1e-12)


@pytest.mark.parametrize("kind", MESHES)
def test_affine_map_gives_its_matrix(kind):
    V, T = MESHES[kind]()
    m, d = len(T), V.shape[1]
    rng = np.random.default_rng(1)
    M, t = rng.normal(size=(d, d)), rng.normal(size=d)
    U = V @ M.T + t  # x -> M x + t, row-wise
    A = apply(differential_operator(V, T), U, m, d)
    np.testing.assert_allclose(A, np.broadcast_to(M, (m, d, d)), atol=1e-11)
    np.testing.assert_allclose(element_differentials(V, T, U), A, atol=1e-11)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=9, max_size=9), st.integers(0, 2**31 - 1))
def test_affine_property_random_tets(entries, seed):
    V, T = perturbed(bar(3, 3, 3), seed=seed)
    M = np.array(entries).reshape(3, 3)
    A = apply(differential_operator(V, T), V @ M.T, len(T), 3)
    np.testing.assert_allclose(A, np.broadcast_to(M, A.shape), atol=1e-9 * (1 + np.abs(M).max()))


@pytest.mark.parametrize("kind", MESHES)
def test_matches_eq13_centering_formula(kind):
    """A_j [v] E = [u] E, solved with a pseudo-inverse (no edge matrices involved)."""
    V, T = MESHES[kind]()
    m, d = len(T), V.shape[1]
    U = np.random.default_rng(2).normal(size=V.shape)  # an arbitrary, non-affine map
    A = apply(differential_operator(V, T), U, m, d)
    E = np.eye(d + 1) - np.ones((d + 1, d + 1)) / (d + 1)
    for j in range(0, m, max(1, m // 15)):
        Vj, Uj = V[T[j]].T, U[T[j]].T  # (d, d+1), columns are vertices
        Aj = Uj @ E @ np.linalg.pinv(Vj @ E)
        np.testing.assert_allclose(A[j], Aj, atol=1e-10)
        np.testing.assert_allclose(A[j] @ Vj @ E, Uj @ E, atol=1e-10)


def test_operator_layout_is_row_major():
    """Row j*d*d + a*d + b depends only on coordinate a of the vertices of element j."""
    V, T = perturbed(bar(3, 3, 2))
    d = 3
    D = differential_operator(V, T).tocsr()
    assert isinstance(D, sp.csr_matrix)
    assert np.all(np.diff(D.indptr) == d + 1)
    for j in (0, 5, len(T) - 1):
        for a in range(d):
            for b in range(d):
                cols = D.indices[D.indptr[j * d * d + a * d + b]:D.indptr[j * d * d + a * d + b + 1]]
                assert sorted(cols.tolist()) == sorted((T[j] * d + a).tolist())
    # rows of every element sum to zero over its vertices (translations do not change A)
    shift = np.tile([1.0, -2.0, 0.5], len(V))
    np.testing.assert_allclose(D @ shift, 0, atol=1e-12)


def test_gradients_are_barycentric():
    V, T = MESHES["tets"]()
    G = barycentric_gradients(V, T)
    np.testing.assert_allclose(G.sum(axis=1), 0, atol=1e-12)  # sum of barycentric coords is 1
    # gradient of lambda_k is perpendicular to the opposite face: lambda_k(v_i) = delta_ki
    P = V[T]
    lam = np.einsum("jkb,jib->jki", G, P - P[:, :1]) + (np.arange(4)[:, None] == 0)
    np.testing.assert_allclose(lam, np.broadcast_to(np.eye(4), lam.shape), atol=1e-12)


def cayley_menger_volume(P):
    """Volume of a tet from its 6 squared edge lengths (Cayley-Menger determinant)."""
    D2 = ((P[:, None, :] - P[None, :, :]) ** 2).sum(-1)
    CM = np.ones((5, 5))
    CM[0, 0] = 0
    CM[1:, 1:] = D2
    return math.sqrt(np.linalg.det(CM) / 288.0)


def test_tet_volumes_match_convex_hull_and_cayley_menger():
    V, T = MESHES["tets"]()
    vol = element_volumes(V, T, normalize=False)
    for j in range(len(T)):
        P = V[T[j]]
        assert vol[j] == pytest.approx(ConvexHull(P).volume, rel=1e-9)
        assert vol[j] == pytest.approx(cayley_menger_volume(P), rel=1e-6)
    assert element_volumes(V, T).sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all(signed_volumes(V, T) > 0)


def test_triangle_areas_match_heron():
    V, T = MESHES["triangles"]()
    area = element_volumes(V, T, normalize=False)
    P = V[T]
    a, b, c = (np.linalg.norm(P[:, i] - P[:, k], axis=1) for i, k in ((0, 1), (1, 2), (2, 0)))
    s = (a + b + c) / 2
    np.testing.assert_allclose(area, np.sqrt(s * (s - a) * (s - b) * (s - c)), rtol=1e-8)


def test_signed_volume_sign_flips_with_orientation():
    V, T = bar(3, 2, 2)
    Tf = T.copy()
    Tf[:, [1, 2]] = Tf[:, [2, 1]]
    np.testing.assert_allclose(signed_volumes(V, Tf), -signed_volumes(V, T))
    np.testing.assert_allclose(signed_volumes(V, T), 1 / 6)


def test_degenerate_element_is_reported():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0]], float)
    T = np.array([[0, 1, 2, 3], [0, 1, 4, 2]])  # second tet is flat (z = 0)
    with pytest.raises(MeshError, match=r"element 1 .*degenerate"):
        differential_operator(V, T)


def test_bad_shapes_are_reported():
    V, T = bar(3, 2, 2)
    with pytest.raises(MeshError, match="shape"):
        differential_operator(V, T[:, :3])
    with pytest.raises(MeshError, match="element 0"):
        differential_operator(V, T + 100)


def test_operator_on_60k_tets_has_d_plus_1_entries_per_row_and_maps_affine_exactly():
    """Speed is a benchmark matter (benchmarks/); here: the large operator is still exact."""
    V, T = cube(23)  # 63,888 tets
    assert len(T) > 60_000
    D = differential_operator(V, T)
    assert D.nnz == len(T) * 9 * 4
    M = np.array([[1.0, 0.2, 0.0], [0.0, 0.9, -0.3], [0.1, 0.0, 1.2]])
    A = (D @ (V @ M.T + 3.0).ravel()).reshape(-1, 3, 3)
    np.testing.assert_allclose(A, np.broadcast_to(M, A.shape), atol=1e-10)
