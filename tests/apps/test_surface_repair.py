"""The self-intersection repair before fTetWild (issue 15, item 3: the cow, whose tail passes into the rump)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from singval.apps.parameterization import prepare
from singval.apps.parameterization.sources import load_source, tet_mesh
from singval.apps.parameterization.surface_repair import repair_self_intersections, self_intersecting_faces
from singval.errors import MeshError
from singval.mesh import boundary_faces

pv = pytest.importorskip("pyvista")
pytest.importorskip("pymeshlab")


def _euler_genus_closed(V: np.ndarray, F: np.ndarray) -> tuple[int, bool]:
    """Genus from V − E + F = 2 − 2g, and whether every edge has exactly two triangles (written here, not singval's)."""
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    chi = len(np.unique(F)) - len(edges) + len(F)
    return (2 - chi) // 2, bool(np.all(counts == 2))


@pytest.fixture(scope="module")
def cow():
    return load_source("cow")


def test_the_cow_intersects_itself_and_the_repair_leaves_a_clean_genus0_surface_near_it(cow):
    assert self_intersecting_faces(cow.V, cow.F).sum() == 89  # pymeshlab's count (singval/data/CREDITS)
    rep, done = repair_self_intersections(cow)
    assert done["self_intersecting_faces"] == 89 and done["faces_after"] == len(rep.F) < len(cow.F)
    assert _euler_genus_closed(rep.V, rep.F) == (0, True)
    assert not self_intersecting_faces(rep.V, rep.F).any()
    # every vertex of the repaired surface is one of the input's (the holes are closed without new vertices)
    d = np.linalg.norm(rep.V[:, None, :] - cow.V[None, :, :], axis=2).min(axis=1)
    assert d.max() <= 1e-12 * np.ptp(cow.V, axis=0).max()
    assert "self-intersections repaired: 89" in rep.origin


def test_a_surface_without_self_intersections_is_left_alone():
    s = pv.Sphere(theta_resolution=12, phi_resolution=12).triangulate().clean()
    src = load_source((np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:].astype(np.int64)), name="ball")
    assert repair_self_intersections(src) is None


def test_fTetWild_meshes_the_repaired_cow_with_a_genus0_boundary(cow, tmp_path):
    """The unrepaired cow's fTetWild boundary has genus 1 at edge lengths 0.035-0.1 (measured, not asserted:
    fTetWild is not deterministic); the repaired one encloses one volume without a tunnel."""
    rep, _ = repair_self_intersections(cow)
    V, T = tet_mesh(rep, 0.1, cache=False)  # tet_mesh itself raises MeshError for another genus
    assert _euler_genus_closed(V, boundary_faces(T)) == (0, True)


def test_prepare_meshes_the_repaired_surface_after_a_rejected_first_mesh(cow, monkeypatch, tmp_path):
    """The first fTetWild mesh is rejected (genus 1); the later attempts get the repaired surface."""
    from singval.mesh import cube

    tw = sys.modules["singval.mesh.tetrahedralize"]
    Vc, Tc = cube(5)
    c = Vc[Tc].mean(axis=1)
    mid = (Vc.min(0) + Vc.max(0)) / 2
    tunnel = (np.abs(c[:, 0] - mid[0]) < 1.0) & (np.abs(c[:, 1] - mid[1]) < 1.0)
    from singval.mesh.validate import remove_unused_vertices

    bad = remove_unused_vertices(Vc, Tc[~tunnel])[:2]
    faces: list[int] = []

    def fake(V, F, **kw):
        faces.append(len(F))
        if len(faces) == 1:
            return bad
        raise MeshError("stop here")  # the later attempts' input is what this test is about

    monkeypatch.setattr(tw, "tetrahedralize", fake)
    with pytest.raises(MeshError, match=r"genus 1.*intersects itself \(89 triangles\); later attempts mesh it "
                                        r"repaired.*attempt 1"):
        prepare("cow", edge_length_fac=0.1, cache_dir=str(tmp_path))
    assert faces[0] == len(cow.F) and len(faces) == 4
    assert all(n == repair_self_intersections(cow)[1]["faces_after"] for n in faces[1:])
