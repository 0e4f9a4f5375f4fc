"""Round trips through meshio formats, surface loading, errors naming the file, atomic writes."""

import os

import numpy as np
import pytest
import pyvista as pv

from singval.errors import MeshError
from singval.mesh import bar, boundary_faces, load, load_surface, save, square
from singval.mesh import io as mesh_io


@pytest.fixture
def tets():
    V, T = bar(4, 3, 3, spacing=0.5)
    return np.array(V), np.array(T)


def no_temp_files(folder):
    return [p.name for p in folder.iterdir() if ".tmp" in p.name] == []


@pytest.mark.parametrize("ext", [".vtu", ".vtk", ".msh", ".mesh"])
def test_volume_round_trip(tmp_path, tets, ext):
    V, T = tets
    path = save(tmp_path / f"bar{ext}", V, T)
    assert path.exists() and no_temp_files(tmp_path)
    m = load(path)
    assert (m.dim, m.simplex_kind) == (3, "tet")
    np.testing.assert_allclose(m.vertices, V, atol=1e-6)  # .msh/.mesh are text, ~1e-16 here
    np.testing.assert_array_equal(m.elements, T)


def test_vtu_keeps_data(tmp_path, tets):
    import meshio

    V, T = tets
    cond = np.linspace(1, 2, len(T))
    save(tmp_path / "r.vtu", V, T, point_data={"u": V * 2}, cell_data={"distortion": cond})
    raw = meshio.read(tmp_path / "r.vtu")
    np.testing.assert_allclose(raw.cell_data["distortion"][0], cond)
    np.testing.assert_allclose(raw.point_data["u"], V * 2)


def test_planar_round_trip(tmp_path):
    V, T = square(4)
    for ext in (".vtu", ".msh"):
        m = load(save(tmp_path / f"sq{ext}", V, T))
        assert m.dim == 2 and m.n_elements == len(T)
        np.testing.assert_allclose(m.vertices, V)


@pytest.mark.parametrize("ext", [".obj", ".ply", ".off", ".stl"])
def test_surface_round_trip(tmp_path, tets, ext):
    V, T = tets
    F = boundary_faces(T)
    used = np.unique(F)
    remap = np.full(len(V), -1)
    remap[used] = np.arange(len(used))
    Vs, Fs = V[used], remap[F]
    Vr, Fr = load_surface(save(tmp_path / f"s{ext}", Vs, Fs))
    assert Vr.shape[1] == 3 and Fr.dtype == np.int64 and len(Fr) == len(Fs)
    # same triangles as sets of positions (STL re-indexes vertices)
    def key(VV, FF):
        """Triangles as position triples, vertices and triangles in lexicographic order."""
        P = np.round(VV[FF], 5)  # (k, 3, 3)
        P = np.take_along_axis(P, np.lexsort(P.transpose(2, 0, 1)[::-1], axis=-1)[..., None], axis=1)
        flat = P.reshape(len(P), -1)
        return flat[np.lexsort(flat.T[::-1])]

    np.testing.assert_allclose(key(Vr, Fr), key(Vs, Fs), atol=1e-5)


def test_surface_obj_with_quads_and_slashes(tmp_path):
    c = pv.Cube()  # 8 points, 6 quads
    lines = [f"v {x} {y} {z}" for x, y, z in c.points]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in q) for q in c.faces.reshape(-1, 5)[:, 1:]]
    (tmp_path / "cube.obj").write_text("\n".join(lines) + "\n")
    V, F = load_surface(tmp_path / "cube.obj")
    assert V.shape == (8, 3) and F.shape == (12, 3)
    from singval.mesh import surface_check

    assert surface_check(V, F, oriented=True, genus=0).closed


def test_load_rejects_surface(tmp_path, tets):
    V, T = tets
    save(tmp_path / "s.obj", V, boundary_faces(T))
    with pytest.raises(MeshError, match=r"s\.obj.*load_surface"):
        load(tmp_path / "s.obj")


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(MeshError, match=r"nope\.vtu: no such file"):
        load(tmp_path / "nope.vtu")
    with pytest.raises(MeshError, match=r"nope\.obj: no such file"):
        load_surface(tmp_path / "nope.obj")
    bad = tmp_path / "garbage.msh"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(MeshError, match=r"garbage\.msh: could not read"):
        load(bad)
    with pytest.raises(MeshError, match="is a folder"):
        load(tmp_path)


def test_no_elements(tmp_path):
    import meshio

    meshio.write(tmp_path / "pts.vtu", meshio.Mesh(np.random.rand(5, 3), [("vertex", np.arange(5)[:, None])]))
    with pytest.raises(MeshError, match=r"pts\.vtu: holds no tets or triangles.*vertex"):
        load(tmp_path / "pts.vtu")


def test_bad_save_arguments(tmp_path, tets):
    V, T = tets
    with pytest.raises(MeshError, match=r"x\.stl.*surfaces only"):
        save(tmp_path / "x.stl", V, T)
    with pytest.raises(MeshError, match=r"element data 'q'.*length 72"):
        save(tmp_path / "x.vtu", V, T, cell_data={"q": np.ones(3)})
    with pytest.raises(MeshError, match=r"x\.vtu: T: element 0"):
        save(tmp_path / "x.vtu", V, T + 1000)
    assert not (tmp_path / "x.vtu").exists()


def test_write_is_atomic(tmp_path, tets, monkeypatch):
    V, T = tets
    path = save(tmp_path / "result.vtu", V, T)
    before = path.read_bytes()

    import meshio

    def broken_write(filename, mesh, *a, **k):
        with open(filename, "w") as fh:
            fh.write("<partial")
        raise OSError("disk full")

    monkeypatch.setattr(meshio, "write", broken_write)
    with pytest.raises(MeshError, match=r"result\.vtu: could not write.*unchanged"):
        save(path, V * 3, T)
    assert path.read_bytes() == before
    assert no_temp_files(tmp_path)
    assert mesh_io.SURFACE_FORMATS  # module attribute documented for callers


def test_save_creates_folders_and_permissions(tmp_path, tets):
    p = save(tmp_path / "a" / "b" / "m.vtu", *tets)
    assert p.exists()
    assert os.stat(p).st_mode & 0o777 == 0o644
