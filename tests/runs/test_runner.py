"""run_config end to end on tiny meshes: the folder contract, statuses and exit codes, atomicity."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import meshio
import numpy as np
import pytest

from singval.config import load_config
from singval.runs import apps as run_apps
from singval.runs import run_config
from singval.runs.setup import build_handles, select_corners

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import rx, ry, tiny_deformation  # noqa: E402

TINY = tiny_deformation()

# the moved end pulled 3 units away: a bi(1.0001) bound (near-isometry) cannot hold
IMPOSSIBLE = TINY.replace("transform: {rotate: [[x, 45]]}", "transform: {translate: [3, 0, 0]}").replace(
    "{type: bcd, k: 1.3}", "{type: bi, k: 1.0001}")

FILES = {"result.json", "run.log", "mesh.vtu", "convergence.png", "distortion_hist.png", "render.png"}


def write(folder: Path, text: str, name: str = "tiny.yaml") -> Path:
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def no_staging_left(parent: Path) -> bool:
    return not [p for p in parent.iterdir() if ".partial-" in p.name or ".old-" in p.name]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    cfg = write(d, TINY)
    outcome = run_config(cfg, out=d / "out", quiet=True)
    return cfg, outcome


def test_tiny_run_writes_every_file_and_certifies(tiny_run):
    _, outcome = tiny_run
    assert outcome.status == "certified" and outcome.exit_code == 0, outcome.message
    out = outcome.out_dir
    assert {p.name for p in out.iterdir()} >= FILES
    assert no_staging_left(out.parent)
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "certified" and res["exit_code"] == 0 and res["app"] == "deformation"
    assert res["solver"]["name"] and res["solver"]["version"]
    assert res["config"]["constraints"] == [{"type": "bcd", "k": 1.3}]
    assert res["config"]["loop"]["phase1"] == "auto"  # resolved defaults are recorded
    assert res["iterations"] == len([r for r in res["history"] if r["phase"] == "main"]) >= 1
    for row in res["history"]:
        assert {"phase", "objective"} <= set(row)
    main = [r for r in res["history"] if r["phase"] == "main"]
    assert all("compile_time" in r and "solve_time" in r for r in main)
    assert res["totals"]["solve_time"] > 0 and res["totals"]["wall_time"] > 0
    for key in ("max_sigma_max", "min_sigma_min", "max_distortion", "flips", "worst_violation"):
        assert key in res["certificate"]
    assert "main" in (out / "run.log").read_text()
    for png in ("convergence.png", "distortion_hist.png", "render.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_certificate_matches_independent_svd_of_the_vtu(tiny_run):
    from singval.mesh import differential_operator

    _, outcome = tiny_run
    res = json.loads((outcome.out_dir / "result.json").read_text())
    m = meshio.read(outcome.out_dir / "mesh.vtu")
    T = m.cells_dict["tetra"]
    U = np.asarray(m.points, float)
    V = np.asarray(m.point_data["rest"], float)
    assert not np.allclose(U, V)  # the handles moved
    D = differential_operator(V, T)
    A = (D @ U.ravel()).reshape(len(T), 3, 3)
    s = np.linalg.svd(A, compute_uv=False)
    dist = s[:, 0] / s[:, -1]
    c = res["certificate"]
    assert c["max_sigma_max"] == pytest.approx(s[:, 0].max(), rel=1e-9)
    assert c["min_sigma_min"] == pytest.approx(s[:, -1].min(), rel=1e-9)
    assert c["max_distortion"] == pytest.approx(dist.max(), rel=1e-9)
    assert c["flips"] == int(np.sum(np.linalg.det(A) < 0)) == 0
    assert dist.max() <= 1.3 * (1 + 1e-4)  # the bcd bound holds
    assert dist.max() > 1.29  # ... and is active
    cd = {k: v[0] for k, v in m.cell_data.items()}
    np.testing.assert_allclose(cd["distortion"], dist, rtol=1e-9)
    np.testing.assert_allclose(cd["sigma_max"], s[:, 0], rtol=1e-9)
    np.testing.assert_allclose(cd["sigma_min"], s[:, -1], rtol=1e-9)
    np.testing.assert_allclose(cd["det"], np.linalg.det(A), rtol=1e-9)


def test_existing_folder_refused_then_replaced_with_force(tiny_run, tmp_path, monkeypatch):
    cfg, _ = tiny_run
    out = tmp_path / "run"
    out.mkdir()
    (out / "result.json").write_text('{"old": true}')
    refused = run_config(cfg, out=out, quiet=True)
    assert refused.exit_code == 2 and refused.status == "invalid" and refused.out_dir is None
    assert "already exists" in refused.message and "--force" in refused.message
    assert (out / "result.json").read_text() == '{"old": true}' and len(list(out.iterdir())) == 1
    # a fake app keeps this fast: replacing is about folders, not maths
    real = run_apps.RUNNERS["deformation"]
    fake = _fake_runner(real, lambda r: r)
    monkeypatch.setitem(run_apps.RUNNERS, "deformation", fake)
    replaced = run_config(cfg, out=out, force=True, quiet=True)
    assert replaced.exit_code == 0, replaced.message
    assert json.loads((out / "result.json").read_text())["status"] == "certified"
    assert no_staging_left(tmp_path)


def test_force_never_replaces_a_folder_that_is_not_a_run(tiny_run, tmp_path):
    cfg, _ = tiny_run
    out = tmp_path / "precious"
    out.mkdir()
    (out / "thesis.tex").write_text("keep me")
    o = run_config(cfg, out=out, force=True, quiet=True)
    assert o.exit_code == 2 and "not a singval run folder" in o.message
    assert (out / "thesis.tex").read_text() == "keep me"


_CACHED: dict = {}


def _fake_runner(real, edit):
    """A runner returning (an edited copy of) the tiny run's MapResult without solving."""
    import dataclasses

    def run(cfg, inputs, progress):
        if "result" not in _CACHED:
            _CACHED["result"] = real.run(cfg, inputs, lambda row: None)
        res = _CACHED["result"]
        for row in res.iterations:
            progress(row)
        return edit(dataclasses.replace(res))

    return dataclasses.replace(real, run=run)


def test_bound_violated_gives_exit_3_and_says_so(tiny_run, tmp_path, monkeypatch):
    cfg, _ = tiny_run
    real = run_apps.RUNNERS["deformation"]

    def break_it(res):  # the app's map, slightly scaled on one side: the bcd bound breaks
        U = res.U.copy()
        U[:, 0] *= 1.0 + 0.5 * (res.V[:, 0] > 2)
        import dataclasses

        return dataclasses.replace(res, U=U)

    monkeypatch.setitem(run_apps.RUNNERS, "deformation", _fake_runner(real, break_it))
    o = run_config(cfg, out=tmp_path / "v", quiet=True)
    assert o.status == "bound_violated" and o.exit_code == 3
    assert "BOUND VIOLATED" in o.message
    res = json.loads((tmp_path / "v" / "result.json").read_text())
    assert res["status"] == "bound_violated" and res["exit_code"] == 3
    assert res["certificate"]["worst_violation"] > 1e-4 and not res["certificate"]["ok"]
    assert res["notes"] and "independent SVD certificate" in res["notes"][0]

    # the app's own verdict is honoured too
    monkeypatch.setitem(run_apps.RUNNERS, "deformation",
                        _fake_runner(real, lambda r: __import__("dataclasses").replace(r, status="bound_violated")))
    o = run_config(cfg, out=tmp_path / "v2", quiet=True)
    assert o.exit_code == 3


@pytest.mark.parametrize("exc", [RuntimeError("boom"), KeyboardInterrupt()])
def test_interrupted_run_leaves_no_folder(tiny_run, tmp_path, monkeypatch, exc):
    cfg, _ = tiny_run
    real = run_apps.RUNNERS["deformation"]

    def run(cfg, inputs, progress):
        progress({"phase": "main", "index": 0, "objective": 1.0})
        raise exc

    import dataclasses

    monkeypatch.setitem(run_apps.RUNNERS, "deformation", dataclasses.replace(real, run=run))
    with pytest.raises(type(exc)):
        run_config(cfg, out=tmp_path / "x", quiet=True)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_forced_run_keeps_the_old_folder(tiny_run, tmp_path, monkeypatch):
    cfg, _ = tiny_run
    out = tmp_path / "keep"
    out.mkdir()
    (out / "result.json").write_text('{"old": true}')
    real = run_apps.RUNNERS["deformation"]

    def run(cfg, inputs, progress):
        raise KeyboardInterrupt

    import dataclasses

    monkeypatch.setitem(run_apps.RUNNERS, "deformation", dataclasses.replace(real, run=run))
    with pytest.raises(KeyboardInterrupt):
        run_config(cfg, out=out, force=True, quiet=True)
    assert (out / "result.json").read_text() == '{"old": true}'
    assert [p.name for p in tmp_path.iterdir()] == ["keep"]


def test_impossible_bound_is_infeasible_with_a_complete_folder(tmp_path):
    cfg = write(tmp_path, IMPOSSIBLE)
    o = run_config(cfg, out=tmp_path / "inf", quiet=True)
    assert o.status == "infeasible" and o.exit_code == 1
    res = json.loads((tmp_path / "inf" / "result.json").read_text())
    assert res["status"] == "infeasible" and res["exit_code"] == 1
    assert res["error"]["type"] == "infeasible" and res["error"]["message"]
    assert res["certificate"] is None and res["history"]
    assert {"result.json", "run.log", "convergence.png"} <= {p.name for p in (tmp_path / "inf").iterdir()}
    assert no_staging_left(tmp_path)


def test_solver_error_is_recorded(tiny_run, tmp_path, monkeypatch):
    from singval.errors import SolverError

    cfg, _ = tiny_run
    real = run_apps.RUNNERS["deformation"]

    def run(cfg, inputs, progress):
        raise SolverError("CLARABEL failed: numerical trouble", solver="CLARABEL", status="solver_error")

    import dataclasses

    monkeypatch.setitem(run_apps.RUNNERS, "deformation", dataclasses.replace(real, run=run))
    o = run_config(cfg, out=tmp_path / "se", quiet=True)
    assert o.status == "solver_error" and o.exit_code == 1
    res = json.loads((tmp_path / "se" / "result.json").read_text())
    assert res["error"]["message"] == "CLARABEL failed: numerical trouble" and res["solver"]["name"] == "CLARABEL"


def test_bad_input_writes_nothing(tmp_path):
    # a box that selects nothing: named with its key and line, nothing written
    cfg = write(tmp_path, TINY.replace("box: {min: [4, null, null]}", "box: {min: [40, null, null]}"))
    o = run_config(cfg, out=tmp_path / "o", quiet=True)
    assert o.exit_code == 2 and o.out_dir is None
    assert o.message.startswith(f"{cfg}:5: handles.1 (moved): ") and "no vertex" in o.message
    cfg2 = write(tmp_path, TINY, "t2.yaml")
    o = run_config(cfg2, out=tmp_path / "o", solver="NOSUCHSOLVER", quiet=True)
    assert o.exit_code == 2 and "solver.name" in o.message and "NOSUCHSOLVER" in o.message
    o = run_config(cfg2, out=tmp_path / "o", overrides=["constraints.0.k=0.9"], quiet=True)
    assert o.exit_code == 2 and "--set constraints.0.k=0.9" in o.message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t2.yaml", "tiny.yaml"]


# -------------------------------------------------------------------------------------------- setup


def test_figure2_handle_targets_follow_the_setup():
    """p' = M^T (p - c) + c + [-15, 0, -2.5], M = Rx(70) Ry(45), c = [15, 3, 3] (paper/setups.md)."""
    from singval.apps.handles import rotation_matrix
    from singval.runs.setup import build_mesh

    M = rx(70) @ ry(45)
    np.testing.assert_allclose(rotation_matrix(3, [("x", -70), ("y", -45)]), M.T, atol=1e-12)
    cfg = load_config(Path(__file__).resolve().parents[2] / "configs" / "bar_arap_bcd.yaml",
                      ["mesh.counts=[30,5,5]"])
    V, T = build_mesh(cfg.mesh)
    assert V.shape == (750, 3) and T.shape == (2784, 4)
    fixed, moved = build_handles(cfg.handles, V)
    assert np.all(V[fixed.vertices, 0] <= 2) and len(fixed.vertices) == 50
    np.testing.assert_array_equal(fixed.targets, V[fixed.vertices])
    assert np.all(V[moved.vertices, 0] == 30) and len(moved.vertices) == 25
    c = np.array([15, 3, 3])
    expect = (M.T @ (V[moved.vertices] - c).T).T + c + np.array([-15, 0, -2.5])
    np.testing.assert_allclose(moved.targets, expect, atol=1e-12)


def test_default_bar_grid_spacing():
    from singval.runs.setup import build_mesh

    cfg = load_config(Path(__file__).resolve().parents[2] / "configs" / "bar_arap.yaml")
    V, T = build_mesh(cfg.mesh)
    assert V.shape == (135, 3) and T.shape == (336, 4)
    np.testing.assert_allclose(V.min(0), [1, 1, 1])
    np.testing.assert_allclose(V.max(0), [30, 5, 5])


def test_corners_and_jitter():
    from singval.config.models import HandleSpec
    from singval.mesh import cube, square

    V = np.asarray(cube(4).vertices)
    idx = select_corners(V)
    assert len(idx) == 8
    assert set(map(tuple, V[idx])) == {(x, y, z) for x in (1, 4) for y in (1, 4) for z in (1, 4)}
    V2 = np.asarray(square(3).vertices)
    assert len(select_corners(V2)) == 4
    spec = HandleSpec(corners=True, transform={"jitter": {"sigma": 3.0, "seed": 0}})
    (h,) = build_handles([spec], V)
    (h2,) = build_handles([spec], V)
    np.testing.assert_array_equal(h.targets, h2.targets)  # seeded
    noise = h.targets - V[h.vertices]
    assert 1.0 < noise.std() < 5.0


def test_2d_eqc_run_pads_z_and_certifies(tmp_path):
    cfg = write(tmp_path, """\
        app: quasiconformal
        mesh: {generate: square, counts: [4, 4], extent: [[0, 0], [1, 1]]}
        handles:
          - {name: corners, corners: true, transform: {jitter: {sigma: 0.1, seed: 1}}}
        max_outer: 4
        """, "sq.yaml")
    o = run_config(cfg, out=tmp_path / "sq", quiet=True)
    assert o.exit_code == 0, o.message
    m = meshio.read(tmp_path / "sq" / "mesh.vtu")
    assert "triangle" in m.cells_dict and m.points.shape[1] == 3
    assert np.all(m.points[:, 2] == 0) and np.all(m.point_data["rest"][:, 2] == 0)
    res = json.loads((tmp_path / "sq" / "result.json").read_text())
    assert res["mesh"]["dim"] == 2 and res["extra"]["k_monotone"]
    assert res["certificate"]["max_distortion"] == pytest.approx(res["extra"]["final_k"], rel=1e-9)
    assert (tmp_path / "sq" / "render.png").is_file()


def test_run_config_takes_a_model_and_overrides(tiny_run, tmp_path, monkeypatch):
    import dataclasses

    cfg_path, _ = tiny_run
    seen = {}
    real = run_apps.RUNNERS["deformation"]
    fake = _fake_runner(real, lambda r: r)

    def run(cfg, inputs, progress):
        seen["k"] = cfg.constraints[0].k
        return fake.run(cfg, inputs, progress)

    monkeypatch.setitem(run_apps.RUNNERS, "deformation", dataclasses.replace(real, run=run))
    model = load_config(cfg_path)
    o = run_config(model, out=tmp_path / "m", overrides=["constraints.0.k=1.3"], quiet=True)
    assert o.exit_code == 0 and o.out_dir == (tmp_path / "m").absolute() and seen["k"] == 1.3
    assert o.summary["status"] == "certified" and o.summary["certificate"]["flips"] == 0
    o = run_config(model, out=tmp_path / "m2", overrides=["constraints.0.k=0"], quiet=True)
    assert o.exit_code == 2 and "constraints.0.k" in o.message
