"""The rotation apps through ``singval run``: the shipped configs end to end, result.json's facts against an
independent recomputation with scipy from the saved rotations, statuses and exit codes."""

from __future__ import annotations

import dataclasses
import json
import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp
from typer.testing import CliRunner

from singval.config import load_config
from singval.config.models import KarcherMeanConfig, RotationSpec
from singval.runs import apps as run_apps
from singval.runs import run_config
from singval.runs.apps import rotation_from_spec

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
FILES = {"result.json", "run.log", "picture.png", ".singval-run"}


def rot(q) -> Rotation:
    return Rotation.from_quat(np.asarray(q, dtype=float).reshape(-1, 4))


def angle(a: Rotation, b: Rotation) -> np.ndarray:
    return np.atleast_1d(np.degrees((a.inv() * b).magnitude()))


def no_staging_left(parent: Path) -> bool:
    return not [p for p in parent.iterdir() if ".partial-" in p.name or ".old-" in p.name]


def riemannian_mean(R: Rotation, w: np.ndarray, iters: int = 5000) -> Rotation:
    """Reference for the test: plain fixed-step Karcher iteration M <- M exp(Σ w_j log(Mᵀ R_j)) from R[argmax w]."""
    w = np.asarray(w, float) / np.sum(w)
    M = R[int(np.argmax(w))]
    for _ in range(iters):
        step = w @ (M.inv() * R).as_rotvec()
        M = M * Rotation.from_rotvec(step)
        if np.linalg.norm(step) < 1e-15:
            break
    return M


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The three shipped configs, run once each (their default sizes)."""
    d = tmp_path_factory.mktemp("rot")
    out = {}
    for app in ("rotation_geodesic", "karcher_mean", "rotation_explore"):
        o = run_config(CONFIGS / f"{app}.yaml", out=d / app, quiet=True)
        out[app] = (o, json.loads((d / app / "result.json").read_text()))
    return out


@pytest.mark.parametrize("app", ["rotation_geodesic", "karcher_mean", "rotation_explore"])
def test_shipped_configs_certify_and_write_the_folder(runs, app):
    o, res = runs[app]
    assert o.status == "certified" and o.exit_code == 0, o.message
    assert {p.name for p in o.out_dir.iterdir()} >= FILES and no_staging_left(o.out_dir.parent)
    assert res["status"] == "certified" and res["exit_code"] == 0 and res["app"] == app
    assert res["files"] == ["result.json", "run.log", "picture.png"] and res["picture"] == "ok"
    assert res["solver"]["name"] == "CLARABEL" and res["solver"]["version"]
    assert res["config"]["app"] == app and res["config"]["loop"]["max_iters"] == 100  # resolved config
    assert res["certificate"]["ok"] and all(c["ok"] for c in res["certificate"]["checks"].values())
    assert res["iterations"] >= 1 and res["totals"]["wall_time"] > 0 and res["totals"]["app_time"] > 0
    hist = res["history"]
    assert hist and len(hist) == res["totals"]["solves"]
    assert all({"stage", "phase", "objective", "compile_time", "solve_time"} <= set(r) for r in hist)
    assert res["headline"] and res["headline"] in (o.out_dir / "run.log").read_text()
    assert "main" in (o.out_dir / "run.log").read_text()  # per-solve progress lines
    png = (o.out_dir / "picture.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image as mpimg

    img = mpimg.imread(o.out_dir / "picture.png")
    assert img.shape[0] > 400 and img.shape[1] > 800 and img[..., :3].std() > 0.05  # not blank
    assert "scalar last" in res["conventions"]["quaternion"]
    assert res["warnings"] == []


def test_geodesic_facts_match_scipy_slerp_recomputed_from_result_json(runs):
    _, res = runs["rotation_geodesic"]
    cfg = load_config(CONFIGS / "rotation_geodesic.yaml")
    n = cfg.n_segments
    ends = [(a, b) for _, a, b in cfg.endpoints()]
    assert len(res["paths"]) == len(ends) == res["facts"]["n_paths"] == 3
    worst = 0.0
    for p, (a, b) in zip(res["paths"], ends, strict=False):
        path = rot(p["quaternions"])
        assert len(path) == n + 1
        # the ends are the config's rotations (converted here by scipy directly)
        assert angle(path[0], rotation_from_spec(a))[0] < 1e-9 and angle(path[-1], rotation_from_spec(b))[0] < 1e-9
        ref = Slerp([0.0, 1.0], Rotation.concatenate([path[0], path[-1]]))(np.arange(n + 1) / n)
        err = angle(path, ref)
        np.testing.assert_allclose(err, p["slerp_error_deg"], atol=1e-9)
        assert err.max() == pytest.approx(p["max_slerp_error_deg"], abs=1e-9)
        steps = angle(path[:-1], path[1:])
        np.testing.assert_allclose(steps, p["step_angles_deg"], atol=1e-9)
        assert steps.max() - steps.min() == pytest.approx(p["speed_spread_deg"], abs=1e-9)
        assert steps.mean() == pytest.approx(angle(path[0], path[-1])[0] / n, rel=1e-6)  # constant speed
        M = np.asarray(p["matrices"])
        np.testing.assert_allclose(M, path.as_matrix(), atol=1e-9)
        worst = max(worst, err.max())
    f = res["facts"]
    assert f["max_slerp_error_deg"] == pytest.approx(worst, abs=1e-9)
    assert worst < cfg.certify.angle_tol_deg
    assert f["orthogonality_error"] < 1e-12 and f["raw_flips"] == 0
    assert 1 - 1e-4 <= f["raw_sigma_min"] <= f["raw_sigma_max"] < 1 + 1e-3
    c = res["certificate"]
    assert c["min_sigma_min"] == f["raw_sigma_min"]
    assert c["checks"]["slerp_error_deg"]["value"] == f["max_slerp_error_deg"]
    assert res["iterations"] == len([r for r in res["history"] if r["phase"] == "main"])


def test_karcher_facts_match_an_independent_mean(runs):
    _, res = runs["karcher_mean"]
    cfg = load_config(CONFIGS / "karcher_mean.yaml")
    R = Rotation.concatenate([rotation_from_spec(s) for s in cfg.rotations])
    w = np.asarray(cfg.weights) / np.sum(cfg.weights)
    np.testing.assert_allclose(res["inputs"]["weights"], w, atol=1e-12)
    assert angle(rot(res["inputs"]["quat"]), R).max() < 1e-9
    mean = rot(res["mean"]["quat"])
    np.testing.assert_allclose(res["mean"]["matrix"], mean.as_matrix()[0], atol=1e-9)
    assert angle(Rotation.from_rotvec(res["mean"]["rotvec"]), mean[0]) < 1e-9
    f = res["facts"]
    ref = riemannian_mean(R, w)
    assert angle(mean, ref)[0] == pytest.approx(f["angle_to_riemannian_mean_deg"], abs=1e-6)
    assert f["angle_to_riemannian_mean_deg"] < 0.05  # O(1/n²) with n_links = 5
    chordal = R.mean(weights=w)
    assert angle(mean, chordal)[0] == pytest.approx(f["angle_to_chordal_mean_deg"], abs=1e-6)
    assert f["angle_to_chordal_mean_deg"] > 0.1  # the chordal mean is a different point
    assert f["angle_to_discrete_minimiser_deg"] < 1e-3  # the solve found the minimiser of (22)
    np.testing.assert_allclose(angle(R, mean), res["inputs"]["distance_to_mean_deg"], atol=1e-9)
    assert f["in_ball_of_diameter_pi"] and f["max_distance_to_mean_deg"] < 90
    for j, chain in enumerate(res["chains"]["quat"]):  # chains run from input j to the mean
        C = rot(chain)
        assert len(C) == cfg.n_links + 1 and angle(C[0], R[j])[0] < 1e-9 and angle(C[-1], mean[0])[0] < 1e-9
    assert f["raw_sigma_min"] >= 1 - 1e-4 and f["raw_sigma_max"] - 1 < cfg.certify.sigma_tol


def test_explore_facts_match_recomputation(runs):
    from singval.apps.rotations import bilinear_weights, border_deviation

    _, res = runs["rotation_explore"]
    cfg = load_config(CONFIGS / "rotation_explore.yaml")
    g = res["grids"]
    rows, cols = cfg.shape
    C = Rotation.concatenate([rotation_from_spec(s) for s in cfg.corners])
    assert angle(rot(g["corners_quat"]), C).max() < 1e-9
    W = np.asarray(g["weights"])
    np.testing.assert_allclose(W, bilinear_weights((rows, cols)), atol=1e-12)
    ours = rot(g["ours_quat"]).as_matrix().reshape(rows, cols, 3, 3)
    alexa = rot(g["alexa_quat"]).as_matrix().reshape(rows, cols, 3, 3)
    # Alexa's grid, recomputed: exp(Σ w_i log R_i)
    logs = C.as_rotvec()
    mine = Rotation.from_rotvec(W.reshape(-1, 4) @ logs).as_matrix().reshape(rows, cols, 3, 3)
    gap = angle(Rotation.from_matrix(alexa.reshape(-1, 3, 3)), Rotation.from_matrix(mine.reshape(-1, 3, 3)))
    assert gap.max() < 1e-9
    np.testing.assert_allclose(ours[[0, 0, -1, -1], [0, -1, 0, -1]], C.as_matrix(), atol=1e-9)
    # border deviation by the library's closed form on the saved grids vs the writer's numerical search
    f = res["facts"]
    for which, grid in (("ours", ours), ("alexa", alexa)):
        lib = border_deviation(grid, C.as_matrix())
        for side, b in lib.items():
            assert f[f"border_{which}_deg"][side]["curve_deg"] == pytest.approx(b.curve_deg, abs=1e-6)
            assert f[f"border_{which}_deg"][side]["slerp_deg"] == pytest.approx(b.slerp_deg, abs=1e-9)
    assert f["max_border_curve_ours_deg"] < cfg.certify.angle_tol_deg < 0.1 < f["max_border_curve_alexa_deg"]
    assert f["max_angle_to_discrete_minimiser_deg"] < 1e-3
    assert set(f["border_ours_deg"]) == {"top", "bottom", "left", "right"}
    assert f["cells_solved"] == rows * cols - 4


def write(folder: Path, text: str, name: str) -> Path:
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


SMALL = """\
app: rotation_geodesic
from: identity
to: {axis_angle: [1, 2, 3, 100]}
n_segments: 3
"""


def test_violated_certificate_gives_exit_3(tmp_path):
    p = write(tmp_path, SMALL, "g.yaml")
    o = run_config(p, out=tmp_path / "v", overrides=["certify.angle_tol_deg=1e-15"], quiet=True)
    assert o.status == "bound_violated" and o.exit_code == 3
    assert "BOUND VIOLATED" in o.message and "slerp_error_deg" in o.message
    res = json.loads((tmp_path / "v" / "result.json").read_text())
    assert res["exit_code"] == 3 and not res["certificate"]["ok"]
    checks = res["certificate"]["checks"]
    assert not checks["slerp_error_deg"]["ok"] and checks["raw_sigma_min"]["ok"]
    assert (tmp_path / "v" / "picture.png").is_file()


def test_karcher_with_a_broken_raw_sigma_is_violated(tmp_path, monkeypatch):
    """The σmin check reads the solver's raw matrices: a (faked) σmin of 0.9 must not certify."""
    p = write(tmp_path, "app: karcher_mean\nrotations: [identity, {axis_angle: [0, 0, 1, 50]}]\nn_links: 2\n", "k.yaml")
    real = run_apps.RUNNERS["karcher_mean"]

    def run(cfg, inputs, progress):
        sol = real.run(cfg, inputs, progress)
        main = sol.results["main"]
        cert = dataclasses.replace(main.certificate, sigma_min=0.9)
        sol.results["main"] = dataclasses.replace(main, certificate=cert)
        return sol

    monkeypatch.setitem(run_apps.RUNNERS, "karcher_mean", dataclasses.replace(real, run=run))
    o = run_config(p, out=tmp_path / "k", quiet=True)
    assert o.exit_code == 3 and o.status == "bound_violated"
    res = json.loads((tmp_path / "k" / "result.json").read_text())
    assert res["certificate"]["worst_violation"] == pytest.approx(0.1)
    assert any("raw_sigma_min" in n for n in res["notes"])


def test_bad_spec_is_exit_2_and_writes_nothing(tmp_path):
    p = write(tmp_path, SMALL.replace("{axis_angle: [1, 2, 3, 100]}", "{quat: [0, 0, 1, 1]}"), "bad.yaml")
    o = run_config(p, out=tmp_path / "o", quiet=True)
    assert o.exit_code == 2 and o.status == "invalid" and o.out_dir is None
    assert o.message.startswith(f"{p}:3: to.quat: not a unit quaternion")
    o = run_config(p, out=tmp_path / "o", overrides=["to.normalize=true"], quiet=True)  # the clear rule
    assert o.exit_code == 0, o.message
    o = run_config(write(tmp_path, SMALL, "g.yaml"), out=tmp_path / "o2", solver="NOSUCH", quiet=True)
    assert o.exit_code == 2 and "solver.name" in o.message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "g.yaml", "o"]


def test_existing_folder_needs_force(tmp_path):
    p = write(tmp_path, SMALL, "g.yaml")
    assert run_config(p, out=tmp_path / "r", quiet=True).exit_code == 0
    again = run_config(p, out=tmp_path / "r", quiet=True)
    assert again.exit_code == 2 and "--force" in again.message
    forced = run_config(p, out=tmp_path / "r", overrides=["n_segments=2"], force=True, quiet=True)
    assert forced.exit_code == 0
    res = json.loads((tmp_path / "r" / "result.json").read_text())
    assert res["config"]["n_segments"] == 2 and len(res["paths"][0]["quaternions"]) == 3
    assert no_staging_left(tmp_path)


def test_solver_failure_is_exit_1(tmp_path, monkeypatch):
    from singval.errors import SolverError

    p = write(tmp_path, SMALL, "g.yaml")
    real = run_apps.RUNNERS["rotation_geodesic"]

    def run(cfg, inputs, progress):
        raise SolverError("CLARABEL failed: numerical trouble", solver="CLARABEL", status="solver_error")

    monkeypatch.setitem(run_apps.RUNNERS, "rotation_geodesic", dataclasses.replace(real, run=run))
    o = run_config(p, out=tmp_path / "f", quiet=True)
    assert o.exit_code == 1 and o.status == "solver_error"
    res = json.loads((tmp_path / "f" / "result.json").read_text())
    assert res["error"]["message"] == "CLARABEL failed: numerical trouble"


def test_model_with_scipy_rotations_runs_and_warns_when_not_unique(tmp_path):
    R = Rotation.from_euler("x", [[0.0], [125.0], [245.0]], degrees=True)
    cfg = KarcherMeanConfig(app="karcher_mean", name="spread", rotations=R, n_links=1)
    o = run_config(cfg, out=tmp_path / "s", quiet=True)
    assert o.exit_code == 0, o.message
    res = json.loads((tmp_path / "s" / "result.json").read_text())
    assert not res["facts"]["in_ball_of_diameter_pi"]
    assert any("may not be unique" in w for w in res["warnings"])
    # n_links = 1 is the chordal mean
    assert res["facts"]["angle_to_chordal_mean_deg"] < 1e-4
    assert list(res["config"]["rotations"][1]) == ["quat"]
    np.testing.assert_allclose(res["config"]["rotations"][1]["quat"], R[1].as_quat(), atol=1e-15)


def test_single_rotation_mean_and_one_segment_need_no_solve(tmp_path):
    o = run_config(write(tmp_path, "app: karcher_mean\nrotations: [{rotvec: [0.1, 0.2, 0.3], degrees: false}]\n",
                         "one.yaml"), out=tmp_path / "one", quiet=True)
    assert o.exit_code == 0, o.message
    res = json.loads((tmp_path / "one" / "result.json").read_text())
    assert res["iterations"] == 0 and res["history"] == [] and res["solver"]["note"]
    np.testing.assert_allclose(res["mean"]["rotvec"], [0.1, 0.2, 0.3], atol=1e-12)
    o = run_config(write(tmp_path, SMALL.replace("n_segments: 3", "n_segments: 1"), "n1.yaml"), out=tmp_path / "n1",
                   quiet=True)
    assert o.exit_code == 0, o.message
    res = json.loads((tmp_path / "n1" / "result.json").read_text())
    assert res["facts"]["raw_sigma_min"] is None and res["facts"]["max_slerp_error_deg"] < 1e-9


@pytest.mark.parametrize("spec, expected", [
    ({"axis_angle": [0, 0, 2, 90]}, Rotation.from_rotvec([0, 0, np.pi / 2])),
    ({"rotvec": [0, 90, 0], "degrees": True}, Rotation.from_rotvec([0, np.pi / 2, 0])),
    ({"quat": [1, 0, 0, 0], "scalar_first": True}, Rotation.identity()),
    ({"quat": [0, 0, 1, 0]}, Rotation.from_rotvec([0, 0, np.pi])),
    ({"euler": {"seq": "ZYX", "angles": [10, 20, 30], "degrees": True}},
     Rotation.from_euler("ZYX", [10, 20, 30], degrees=True)),
    ({"euler": {"seq": "y", "angles": [0.5], "degrees": False}}, Rotation.from_rotvec([0, 0.5, 0])),
    ({"mrp": [0, 0, 1]}, Rotation.from_rotvec([0, 0, np.pi])),
    ({"matrix": [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]}, Rotation.from_rotvec([0, np.pi / 2, 0])),
    ("identity", Rotation.identity()),
])
def test_every_spec_form_converts_like_scipy(spec, expected):
    got = rotation_from_spec(RotationSpec.model_validate(spec))
    assert angle(got, expected) < 1e-12


def test_cli_runs_and_validates(tmp_path):
    from singval.cli import app

    r = CliRunner().invoke(app, ["validate", *[str(CONFIGS / f"{a}.yaml") for a in
                                               ("rotation_geodesic", "karcher_mean", "rotation_explore")], "--inputs"])
    assert r.exit_code == 0, r.output
    assert r.output.count("OK ") == 3
    p = write(tmp_path, SMALL, "g.yaml")
    r = CliRunner().invoke(app, ["run", str(p), "--out", str(tmp_path / "c"), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "certified: outputs in" in r.output
    r = CliRunner().invoke(app, ["run", str(p), "--out", str(tmp_path / "c"), "--quiet"])
    assert r.exit_code == 2 and "--force" in r.output
