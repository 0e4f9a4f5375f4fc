"""Adjacency, boundary and surface topology on meshes with known answers."""

import numpy as np
import pytest
import pyvista as pv

from singval.errors import MeshError
from singval.mesh import (
    bar,
    boundary_faces,
    boundary_vertices,
    face_adjacency,
    rectangle,
    signed_volumes,
    surface_check,
    surface_info,
    unique_edges,
)


def sphere_surface(res=8):
    s = pv.Sphere(theta_resolution=res, phi_resolution=res)
    return np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:].astype(np.int64)


def torus_surface(nu=12, nv=8, R=2.0, r=0.7):
    """Parametric torus, a periodic nu x nv grid of quads split into triangles."""
    u, v = np.meshgrid(np.arange(nu) * 2 * np.pi / nu, np.arange(nv) * 2 * np.pi / nv, indexing="ij")
    V = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)],
                 -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a, b = i * nv + j, ((i + 1) % nu) * nv + j
    c, d = ((i + 1) % nu) * nv + (j + 1) % nv, i * nv + (j + 1) % nv
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F


def test_face_adjacency_bar_closed_form():
    nx, ny, nz = 30, 5, 5
    T = bar(nx, ny, nz).elements
    cubes = (nx - 1) * (ny - 1) * (nz - 1)
    interior_squares = ((nx - 2) * (ny - 1) * (nz - 1) + (nx - 1) * (ny - 2) * (nz - 1)
                        + (nx - 1) * (ny - 1) * (nz - 2))
    # 6 face pairs inside each Kuhn-split cube, 2 triangle pairs across each interior square
    expected = 6 * cubes + 2 * interior_squares
    pairs = face_adjacency(T)
    assert expected == 5072
    assert pairs.shape == (expected, 2) and pairs.dtype == np.int64
    assert np.all(pairs[:, 0] < pairs[:, 1])
    assert len(np.unique(pairs, axis=0)) == expected
    # every pair really shares 3 vertices
    shared = [len(set(T[i]) & set(T[j])) for i, j in pairs[::97]]
    assert set(shared) == {3}


def test_face_adjacency_two_tets_and_triangles():
    T = np.array([[0, 1, 2, 3], [1, 2, 3, 4], [5, 6, 7, 8]])
    np.testing.assert_array_equal(face_adjacency(T), [[0, 1]])
    Tt = rectangle(4, 3).elements  # 12 triangles
    # 1 pair inside each square + 1 across each interior grid edge
    assert len(face_adjacency(Tt)) == 6 + (2 * 2 + 3 * 1)


def test_face_adjacency_nonmanifold_raises():
    T = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 5]])
    with pytest.raises(MeshError, match=r"face \[0, 1, 2\] is shared by 3 elements \[0, 1, 2\]"):
        face_adjacency(T)


def test_boundary_faces_outward_bar():
    V, T = bar(6, 4, 3)
    F, owner = boundary_faces(T, return_elements=True)
    assert len(F) == 2 * 2 * (5 * 3 + 5 * 2 + 3 * 2)
    # outward: normal points away from the owning tet's centroid
    P = V[F]
    normal = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    out = P.mean(1) - V[T[owner]].mean(1)
    assert np.all((normal * out).sum(1) > 0)
    # divergence theorem: the closed outward surface encloses the mesh volume
    enclosed = np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6
    assert enclosed == pytest.approx(signed_volumes(V, T).sum())
    # the boundary is a closed genus-0 surface
    info = surface_check(V, F, oriented=True, genus=0)
    assert info.n_components == 1


def test_boundary_vertices_bar():
    V, T = bar(30, 5, 5)
    bv = boundary_vertices(T)
    assert len(bv) == 750 - 28 * 3 * 3
    on_box = ((V[bv] == V.min(0)) | (V[bv] == V.max(0))).any(1)
    assert on_box.all()


def test_boundary_edges_2d_counter_clockwise():
    V, T = rectangle(5, 4)
    E = boundary_faces(T)
    assert E.shape == (2 * (4 + 3), 2)
    shoelace = 0.5 * np.sum(V[E[:, 0], 0] * V[E[:, 1], 1] - V[E[:, 1], 0] * V[E[:, 0], 1])
    assert shoelace == pytest.approx(4 * 3)


def test_unique_edges_of_tet():
    np.testing.assert_array_equal(unique_edges(np.array([[3, 1, 0, 2]])),
                                  [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
    V, T = bar(3, 3, 3)
    E = unique_edges(T)
    # Euler characteristic of a ball: V - E + F - T = 1
    n_faces = (4 * len(T) + len(boundary_faces(T))) // 2
    assert len(V) - len(E) + n_faces - len(T) == 1


def test_sphere_is_closed_genus_0():
    V, F = sphere_surface()
    info = surface_check(V, F, oriented=True, genus=0)
    assert info.closed and info.manifold and info.oriented
    assert (info.euler_characteristic, info.genus, info.n_components) == (2, 0, 1)
    assert "genus 0" in info.describe()


def test_torus_is_genus_1():
    V, F = torus_surface()
    info = surface_check(V, F, genus=1)
    assert (info.euler_characteristic, info.genus) == (0, 1)
    with pytest.raises(MeshError, match="genus 1 found, 0 required"):
        surface_check(V, F, genus=0)


def test_two_spheres_two_components():
    V, F = sphere_surface()
    V2, F2 = np.concatenate([V, V + 5]), np.concatenate([F, F + len(V)])
    info = surface_info(V2, F2)
    assert (info.n_components, info.euler_characteristic, info.genus) == (2, 4, 0)


def test_open_surface():
    V, F = sphere_surface()
    F_open = F[1:]  # remove one triangle: a hole with 3 boundary edges
    info = surface_info(V, F_open)
    assert not info.closed
    assert (info.n_boundary_edges, info.n_boundary_loops, info.genus) == (3, 1, 0)
    with pytest.raises(MeshError, match=r"not closed: 3 boundary edges in 1 loop"):
        surface_check(V, F_open)
    surface_check(V, F_open, closed=False)  # allowed when asked


def test_nonmanifold_and_inconsistent_edges():
    V = np.zeros((5, 3))
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # edge (0, 1) in 3 faces
    info = surface_info(V, F)
    assert info.n_nonmanifold_edges == 1 and info.genus is None
    assert info.example_nonmanifold_edge == (0, 1)
    with pytest.raises(MeshError, match=r"1 non-manifold edges .*edge \(0, 1\)"):
        surface_check(V, F, closed=False)
    Vs, Fs = sphere_surface()
    Fs = Fs.copy()
    Fs[0] = Fs[0, ::-1]  # flip one face
    info = surface_info(Vs, Fs)
    assert info.n_inconsistent_edges == 3 and info.closed
    with pytest.raises(MeshError, match="3 edges where neighbouring faces"):
        surface_check(Vs, Fs, oriented=True)


def test_degenerate_face_raises():
    with pytest.raises(MeshError, match=r"face 1 = \[2, 2, 3\]"):
        surface_info(np.zeros((4, 3)), np.array([[0, 1, 2], [2, 2, 3]]))
