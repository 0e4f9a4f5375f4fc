"""validate(): every bad input is reported with its index; fixable problems are fixed."""

import warnings

import numpy as np
import pytest

from singval.errors import MeshError, SingvalError
from singval.mesh import bar, signed_volumes, square, validate


@pytest.fixture
def tets():
    V, T = bar(4, 3, 3)
    return np.array(V), np.array(T)


def test_valid_mesh_passes_unchanged(tets):
    V, T = tets
    V2, T2 = validate(V, T)
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(T2, T)
    assert V2.dtype == np.float64 and T2.dtype == np.int64


def test_valid_triangle_mesh_passes():
    V, T = square(4)
    _, T2 = validate(V, T)
    assert T2.shape == (18, 3)


def test_error_class():
    assert issubclass(MeshError, SingvalError) and issubclass(MeshError, ValueError)


def test_nan_vertex(tets):
    V, T = tets
    V[7, 1] = np.nan
    V[9, 0] = np.inf
    with pytest.raises(MeshError, match=r"vertex 7 .*2 of 36 vertices"):
        validate(V, T)


def test_float_indices(tets):
    V, T = tets
    with pytest.raises(MeshError, match=r"dtype float64.*astype"):
        validate(V, T.astype(float))


def test_wrong_shapes(tets):
    V, T = tets
    with pytest.raises(MeshError, match=r"shape \(\d+, 3\).*\(m, 4\)"):
        validate(V, T[:, :3])
    with pytest.raises(MeshError, match="shape"):
        validate(V[:, :1], T)
    with pytest.raises(MeshError, match="no elements"):
        validate(V, T[:0])


def test_index_out_of_range(tets):
    V, T = tets
    T[5, 2] = len(V)
    T[8, 0] = -1
    with pytest.raises(MeshError, match=r"element 5 .*outside \[0, 36\).*2 element"):
        validate(V, T)


def test_repeated_vertex(tets):
    V, T = tets
    T[2, 3] = T[2, 0]
    with pytest.raises(MeshError, match=r"element 2 .*more than once"):
        validate(V, T)


def test_degenerate_element():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1e-14]], float)
    T = np.array([[0, 1, 2, 3], [0, 1, 4, 2]])
    with pytest.raises(MeshError, match=r"element 1 .*degenerate.*1 of 2"):
        validate(V, T)
    # with a smaller rel_tol the sliver counts as a proper tet, and is found inverted instead
    with pytest.raises(MeshError, match=r"element 1 .*inverted"):
        validate(V, T, rel_tol=1e-16)


def test_mixed_orientation_raises_even_with_orient(tets):
    V, T = tets
    T[4, [1, 2]] = T[4, [2, 1]]
    for orient in (False, True):
        with pytest.raises(MeshError, match=r"element 4 .*inverted.*1 of 72"):
            validate(V, T, orient=orient)


def test_consistently_flipped_mesh(tets):
    V, T = tets
    Tf = T.copy()
    Tf[:, [0, 1]] = Tf[:, [1, 0]]
    with pytest.raises(MeshError, match="orient=True"):
        validate(V, Tf)
    V2, T2 = validate(V, Tf, orient=True)
    assert np.all(signed_volumes(V2, T2) > 0)
    np.testing.assert_array_equal(np.sort(T2, axis=1), np.sort(T, axis=1))


def test_flipped_triangles_fixed():
    V, T = square(3)
    V2, T2 = validate(V, T[:, ::-1], orient=True)
    assert np.all(signed_volumes(V2, T2) > 0)


def test_unused_vertices_dropped_with_warning(tets):
    V, T = tets
    # insert two unused vertices at positions 0 and 10
    extra = np.array([[100.0, 0, 0], [0, 100.0, 0]])
    Vx = np.insert(V, [0, 9], extra, axis=0)
    old_to_new = np.delete(np.arange(len(Vx)), [0, 10])
    Tx = old_to_new[T]
    with pytest.warns(UserWarning, match=r"dropped 2 unused vertices \(e\.g\. vertex 0\)"):
        V2, T2 = validate(Vx, Tx)
    np.testing.assert_array_equal(V2, V)
    np.testing.assert_array_equal(T2, T)
    np.testing.assert_array_equal(V2[T2], Vx[Tx])


def test_where_prefix(tets):
    V, T = tets
    V[0, 0] = np.nan
    with pytest.raises(MeshError, match=r"^bunny\.vtu: vertex 0"):
        validate(V, T, where="bunny.vtu")


def test_no_warning_for_clean_mesh(tets):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        validate(*tets)
