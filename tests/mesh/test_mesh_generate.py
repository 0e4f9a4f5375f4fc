"""Structured grids: the paper's bar and cube, conformity of the Kuhn split, 2D grids."""

import numpy as np
import pytest

from singval.errors import MeshError
from singval.mesh import Mesh, bar, cube, element_volumes, rectangle, signed_volumes, square


def face_counts(T):
    """How many elements use each (sorted) face; independent of singval.mesh.topology."""
    k = T.shape[1]
    faces = np.concatenate([np.delete(T, i, axis=1) for i in range(k)])
    _, counts = np.unique(np.sort(faces, axis=1), axis=0, return_counts=True)
    return counts


def test_figure2_bar():
    V, T = bar(30, 5, 5)
    assert V.shape == (750, 3) and T.shape == (2784, 4)
    assert V.dtype == np.float64 and T.dtype == np.int64
    for a, n in enumerate((30, 5, 5)):
        np.testing.assert_array_equal(np.unique(V[:, a]), np.arange(1, n + 1))
    # the setups' handle rules apply literally
    assert (V[:, 0] <= 2).sum() == 2 * 25
    assert (V[:, 0] == 30).sum() == 25
    vol = signed_volumes(V, T)
    np.testing.assert_allclose(vol, 1 / 6)
    assert vol.sum() == pytest.approx(29 * 4 * 4)


def test_figure1_cube():
    mesh = cube(15)
    assert (mesh.n_vertices, mesh.n_elements) == (3375, 16464)
    assert signed_volumes(*mesh).sum() == pytest.approx(14**3)
    assert np.all(signed_volumes(*mesh) > 0)


def test_kuhn_split_is_conforming():
    nx, ny, nz = 30, 5, 5
    V, T = bar(nx, ny, nz)
    counts = face_counts(T)
    assert set(counts.tolist()) == {1, 2}  # no face in 3+ tets, and no hanging faces
    n_boundary = 2 * 2 * ((nx - 1) * (ny - 1) + (nx - 1) * (nz - 1) + (ny - 1) * (nz - 1))
    assert n_boundary == 2 * (29 * 4 + 29 * 4 + 4 * 4) * 2
    assert (counts == 1).sum() == n_boundary
    # each boundary triangle lies in a face of the box
    faces = np.concatenate([np.delete(T, i, axis=1) for i in range(4)])
    key, c = np.unique(np.sort(faces, axis=1), axis=0, return_counts=True)
    P = V[key[c == 1]]  # (b, 3, 3)
    lo, hi = V.min(0), V.max(0)
    on_plane = ((lo == P).all(axis=1) | (hi == P).all(axis=1)).any(axis=1)
    assert on_plane.all()


def test_vertex_numbering_and_spacing():
    mesh = bar(4, 3, 2, spacing=(0.5, 2.0, 1.0), origin=(0.0, -1.0, 3.0))
    V = mesh.vertices
    i, j, k = 2, 1, 1
    np.testing.assert_allclose(V[(i * 3 + j) * 2 + k], [0.0 + 0.5 * i, -1.0 + 2.0 * j, 3.0 + k])
    assert signed_volumes(*mesh).sum() == pytest.approx(1.5 * 4.0 * 1.0)
    assert np.all(signed_volumes(*mesh) > 0)


def test_rectangle_and_square():
    V, T = rectangle(4, 3)
    assert V.shape == (12, 2) and T.shape == (12, 3)
    area = signed_volumes(V, T)
    np.testing.assert_allclose(area, 0.5)
    counts = face_counts(T)
    assert set(counts.tolist()) == {1, 2}
    assert (counts == 1).sum() == 2 * (3 + 2)
    m = square(5, spacing=0.25)
    assert (m.n_vertices, m.n_elements, m.dim, m.simplex_kind) == (25, 32, 2, "triangle")
    assert element_volumes(*m, normalize=False).sum() == pytest.approx(1.0)


def test_mesh_container():
    m = bar(3, 2, 2)
    assert isinstance(m, Mesh)
    assert (m.dim, m.n_vertices, m.n_elements, m.simplex_kind) == (3, 12, 12, "tet")
    V, T = m
    assert V is m.vertices and T is m.elements
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 5.0  # read-only
    with pytest.raises(AttributeError):
        m.vertices = np.zeros((3, 3))  # frozen
    with pytest.raises(MeshError, match="shape"):
        Mesh(np.zeros((4, 3)), np.zeros((1, 3), dtype=int))


@pytest.mark.parametrize("args", [(1, 5, 5), (30, 0, 5), (2.5, 2, 2)])
def test_bad_grid_sizes(args):
    with pytest.raises(MeshError, match="at least 2 vertices"):
        bar(*args)


def test_bad_spacing():
    with pytest.raises(MeshError, match="spacing"):
        bar(3, 3, 3, spacing=-1.0)
