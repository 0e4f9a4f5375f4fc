"""fTetWild tetrahedralisation: orientation, enclosed volume, failures, the on-disk cache."""

import importlib
import os

import numpy as np
import pytest
import pyvista as pv

from singval.errors import MeshError
from singval.mesh import (
    boundary_faces,
    cached_tetrahedralize,
    default_cache_dir,
    signed_volumes,
    surface_check,
    tetrahedralize,
    validate,
)

EDGE = 0.2  # coarse: a few hundred tets, about a second


def sphere():
    s = pv.Sphere(theta_resolution=8, phi_resolution=8)
    return np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:].astype(np.int64)


def enclosed_volume(V, F):
    """Divergence theorem over an outward-oriented closed triangle surface."""
    P = V[F]
    return np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    """One real fTetWild run, from an empty working directory (to see what it leaves there)."""
    cwd = tmp_path_factory.mktemp("cwd")
    old = os.getcwd()
    os.chdir(cwd)
    try:
        V, T = tetrahedralize(*sphere(), edge_length_fac=EDGE)
    finally:
        os.chdir(old)
    return V, T, sorted(p.name for p in cwd.iterdir())


@pytest.fixture(scope="module")
def sphere_tets(sphere_run):
    return sphere_run[:2]


def test_sphere_tets_positive_and_fill_the_sphere(sphere_tets):
    Vs, Fs = sphere()
    V, T = sphere_tets
    assert V.shape[1] == 3 and T.shape[1] == 4 and T.dtype == np.int64 and len(T) > 50
    vol = signed_volumes(V, T)
    assert np.all(vol > 0)
    target = enclosed_volume(Vs, Fs)
    assert target == pytest.approx(pv.Sphere(theta_resolution=8, phi_resolution=8).volume)
    assert vol.sum() == pytest.approx(target, rel=0.02)
    # a clean volume mesh: valid, no unused vertices, closed genus-0 boundary
    validate(V, T)
    assert np.unique(T).size == len(V)
    surface_check(V, boundary_faces(T), oriented=True, genus=0)


def test_open_surface_raises():
    V, F = sphere()
    with pytest.raises(MeshError, match="not closed: 3 boundary edges"):
        tetrahedralize(V, F[1:], edge_length_fac=EDGE)
    plane = pv.Plane(i_resolution=3, j_resolution=3).triangulate()
    Vp, Fp = np.asarray(plane.points, float), plane.faces.reshape(-1, 4)[:, 1:]
    with pytest.raises(MeshError, match="no tets"):
        tetrahedralize(Vp, Fp, edge_length_fac=EDGE, check_surface=False)


def test_no_files_left_in_working_directory(sphere_run):
    assert sphere_run[2] == []  # fTetWild's __tracked_surface.stl stays in its sandbox


def test_bad_option_is_reported():
    with pytest.raises(MeshError, match="bad option"):
        tetrahedralize(*sphere(), edge_length_fac=EDGE, no_such_option=1)


def test_bad_input_arrays():
    V, F = sphere()
    with pytest.raises(MeshError, match="shape"):
        tetrahedralize(V[:, :2], F)
    with pytest.raises(MeshError, match="element 0"):
        tetrahedralize(V, F + len(V))


def test_cache_round_trip(tmp_path, monkeypatch, sphere_tets):
    tet_module = importlib.import_module("singval.mesh.tetrahedralize")  # the function shadows it
    V, F = sphere()
    calls = []

    def fake_tetwild(Vs, Fs, options):  # stands in for fTetWild: returns the real run's result
        calls.append(options["edge_length_fac"])
        return sphere_tets

    monkeypatch.setattr(tet_module, "_run_tetwild", fake_tetwild)
    V1, T1 = cached_tetrahedralize(V, F, EDGE, cache_dir=tmp_path)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1 and calls == [EDGE]
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]
    V2, T2 = cached_tetrahedralize(V, F, EDGE, cache_dir=tmp_path)
    assert len(calls) == 1  # served from the cache
    np.testing.assert_array_equal(V1, V2)
    np.testing.assert_array_equal(T1, T2)
    np.testing.assert_array_equal(T2, sphere_tets[1])
    # a different input or parameter is a different entry
    cached_tetrahedralize(V * 2, F, EDGE, cache_dir=tmp_path)
    cached_tetrahedralize(V, F, 0.3, cache_dir=tmp_path)
    assert len(calls) == 3 and len(list(tmp_path.glob("*.npz"))) == 3
    # a corrupt entry is recomputed with a warning, and rewritten
    files[0].write_bytes(b"not an npz")
    with pytest.warns(UserWarning, match="unreadable tetrahedralisation cache"):
        _, T3 = cached_tetrahedralize(V, F, EDGE, cache_dir=tmp_path)
    assert len(calls) == 4 and len(T3) > 0
    cached_tetrahedralize(V, F, EDGE, cache_dir=tmp_path)
    assert len(calls) == 4


def test_default_cache_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("SINGVAL_CACHE", str(tmp_path / "c"))
    assert default_cache_dir() == tmp_path / "c" / "tets"
    monkeypatch.delenv("SINGVAL_CACHE")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert default_cache_dir() == tmp_path / ".cache" / "singval" / "tets"
