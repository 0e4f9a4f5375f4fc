"""The parameterisation app through ``singval run``: the small shipped config end to end, the saved map checked
by numpy SVD from ``mesh.vtu`` against bcd(k), result.json against that recomputation, bad input, exit 3."""

from __future__ import annotations

import dataclasses
import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from singval.apps.parameterization import prepare
from singval.config import load_config
from singval.runs import apps as run_apps
from singval.runs import run_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import check_certified_folder, check_invalid_run  # noqa: E402

pytest.importorskip("pytetwild")
meshio = pytest.importorskip("meshio")

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
NEW = ["param_sphere", "param_bone", "param_airplane", "param_bunny"]
FILES = {"result.json", "run.log", "mesh.vtu", "convergence.png", "distortion_hist.png", "figure3.png", ".singval-run"}
_CAPTURED: dict = {}
#: fTetWild's mesh of the "sphere" sample at param_sphere.yaml's edge length, recorded once (2,141 tets)
SPHERE_TETS = Path(__file__).resolve().parent / "data" / "sphere_tets.npz"


@pytest.fixture(scope="module")
def run(tmp_path_factory, run_capturing):
    """configs/param_sphere.yaml, run once (the app's MapResult is kept for the replay tests)."""
    d = tmp_path_factory.mktemp("param")
    env = {"SINGVAL_CACHE": str(d / "cache")}  # the user's cache is untouched
    # fTetWild is not deterministic (even single-threaded): some of its meshes of this sphere need k > 6 in
    # phase-I, which failed this test at random. The cache gets one recorded mesh (data/sphere_tets.npz).
    tw = sys.modules["singval.mesh.tetrahedralize"]
    with np.load(SPHERE_TETS) as z:
        recorded = (z["V"].astype(np.float64), z["T"].astype(np.int64))
    with pytest.MonkeyPatch.context() as mp:
        for key, value in env.items():
            mp.setenv(key, value)
        mp.setattr(tw, "tetrahedralize", lambda V, F, **kw: recorded)
        prepare("sphere", edge_length_fac=load_config(CONFIGS / "param_sphere.yaml").edge_length_fac)
    return run_capturing("parameterization", CONFIGS / "param_sphere.yaml", d / "sphere", _CAPTURED, env=env)


def differentials(V: np.ndarray, T: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``A_j`` with ``A_j (v_i - v_0) = u_i - u_0`` for the three edges of every tet, by plain numpy."""
    EV = (V[T[:, 1:]] - V[T[:, :1]])  # rows: rest edges
    EU = (U[T[:, 1:]] - U[T[:, :1]])
    return np.transpose(np.linalg.solve(EV, EU), (0, 2, 1))


def test_sphere_run_certifies_and_writes_the_folder(run):
    o, res = run
    check_certified_folder(o, res, "parameterization", FILES)
    assert res["files"] == ["result.json", "run.log", "mesh.vtu", "convergence.png", "distortion_hist.png",
                            "figure3.png"] and res["picture"] == "ok"
    assert res["config"]["surface"] == "sphere" and res["config"]["loop"]["phase1_solver"] == "CLARABEL"
    assert res["solver"]["name"] == "SINGVAL_ADMM" and res["notes"] == [] and res["warnings"] == []
    log = (o.out_dir / "run.log").read_text()
    assert res["headline"] in log and "main" in log and o.message == f"certified: {res['headline']}"
    f = res["facts"]
    assert {"f_init", "f_our", "k", "max_distortion", "flips", "iterations", "times"} <= set(f)
    assert f["k"] == 6 and f["flips"] == 0 and f["certified"] and f["iterations"] == res["iterations"] >= 1
    assert f["times"]["total"] > 0 and res["totals"]["wall_time"] >= f["times"]["total"] * 0.99
    assert res["iterations"] == len([r for r in res["history"] if r.get("stage") == "dirichlet"
                                     and r.get("phase") in ("main", "polish")])
    import matplotlib.image as mpimg

    for png in ("figure3.png", "convergence.png", "distortion_hist.png"):
        img = mpimg.imread(o.out_dir / png)
        assert img.shape[0] > 300 and img[..., :3].std() > 0.05, png  # not blank
    assert mpimg.imread(o.out_dir / "figure3.png").shape[1] > 3 * 512  # four panels side by side


def test_saved_map_meets_the_bound_by_numpy_svd_and_result_json_agrees(run):
    o, res = run
    m = meshio.read(o.out_dir / "mesh.vtu")
    U, T, V = np.asarray(m.points, float), m.cells_dict["tetra"].astype(np.int64), m.point_data["rest"]
    A = differentials(V, T, U)
    s = np.linalg.svd(A, compute_uv=False)
    dist = s[:, 0] / s[:, -1]
    k = res["facts"]["k"]
    assert dist.max() <= k * (1 + 1e-4)
    assert np.all(np.linalg.det(A) > 0)  # flips == 0
    assert res["facts"]["max_distortion"] == pytest.approx(dist.max(), rel=1e-9)
    assert res["certificate"]["max_distortion"] == pytest.approx(dist.max(), rel=1e-9)
    assert res["certificate"]["flips"] == 0 and res["certificate"]["ok"]
    assert res["certificate"]["min_sigma_min"] == pytest.approx(s[:, -1].min(), rel=1e-9)
    # the bound is active somewhere (k matters), as in Table 1
    assert dist.max() > 0.99 * k
    # cell data: distortion and the Dirichlet energy density ||A_j||²_F per tet
    np.testing.assert_allclose(m.cell_data_dict["distortion"]["tetra"], dist, rtol=1e-9)
    dens = np.einsum("mij,mij->m", A, A)
    np.testing.assert_allclose(m.cell_data_dict["dirichlet"]["tetra"], dens, rtol=1e-9)
    # f_our = Σ |t_j| ||A_j||² on the unit-volume rest mesh; the optimisation lowered it from f_init
    vol = np.abs(np.linalg.det(V[T[:, 1:]] - V[T[:, :1]])) / 6.0
    assert vol.sum() == pytest.approx(1.0, rel=1e-9)
    f = res["facts"]
    assert f["f_our"] == pytest.approx(float(vol @ dens), rel=1e-9)
    assert f["f_our"] == pytest.approx(f["f_our_app"], rel=1e-6) == pytest.approx(res["objective"], rel=1e-6)
    assert 3.0 < f["f_our"] < f["f_init"]  # > 3: no volume-preserving similarity maps a ball onto a cube
    assert f["n_tets"] == len(T) and f["n_vertices"] == len(V)
    # every boundary vertex of the rest mesh lies on the surface of [-1/2, 1/2]³
    faces = np.sort(np.concatenate([T[:, [1, 2, 3]], T[:, [0, 2, 3]], T[:, [0, 1, 3]], T[:, [0, 1, 2]]]), axis=1)
    uniq, count = np.unique(faces, axis=0, return_counts=True)
    b = np.unique(uniq[count == 1])
    np.testing.assert_allclose(np.abs(U[b]).max(axis=1), 0.5, atol=1e-9)
    assert np.abs(U).max() <= 0.5 + 1e-9 and f["n_boundary_vertices"] == b.size


def test_a_broken_map_is_bound_violated_exit_3(run, tmp_path, monkeypatch):
    real = run_apps.RUNNERS["parameterization"]

    def replay(cfg, inputs, progress):  # the app's map, stretched along x: bcd(6) breaks everywhere
        r = _CAPTURED["result"]
        return dataclasses.replace(r, U=r.U * np.array([10.0, 1.0, 1.0]))

    monkeypatch.setitem(run_apps.RUNNERS, "parameterization", dataclasses.replace(real, run=replay))
    o = run_config(CONFIGS / "param_sphere.yaml", out=tmp_path / "v", quiet=True)
    assert o.status == "bound_violated" and o.exit_code == 3 and "BOUND VIOLATED" in o.message
    res = json.loads((tmp_path / "v" / "result.json").read_text())
    assert res["exit_code"] == 3 and not res["certificate"]["ok"] and not res["facts"]["certified"]
    assert res["facts"]["max_distortion"] > 6 and "independent SVD certificate" in res["notes"][0]


def write(folder: Path, text: str, name: str = "p.yaml") -> Path:
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


GOOD = "app: parameterization\nsurface: sphere\nedge_length_fac: 0.2\nk: 8\n"


@pytest.mark.parametrize("text, where, expected", [
    (GOOD.replace("sphere", "sphre"), 2, ("surface: unknown sample mesh 'sphre' (did you mean 'sphere'?); use one "
                                          "of airplane, bone, bunny, cow, sphere, frog-liver, frog-heart, frog-kidney, "
                                          "frog-brain, frog-lung, or the path of a surface file")),
    (GOOD.replace("sphere", "nowhere/ball.obj"), 2, "surface: no such surface file"),
    (GOOD.replace("k: 8", "k: 1"), 4, "k: k must be > 1"),
    (GOOD.replace("k: 8", "k: 0.5"), 4, "k: k must be > 1"),
    (GOOD + "edge_length: 0.1\n", 5, "edge_length: unknown key 'edge_length' (did you mean 'edge_length_fac'?)"),
    (GOOD + "loop: {max_iter: 3}\n", 5, "loop.max_iter: unknown key 'max_iter' (did you mean 'max_iters'?)"),
    (GOOD + "tetwild: {eps: 0.01}\n", 5, "tetwild.eps: unknown key 'eps'"),
    (GOOD.replace("0.2", "0"), 3, "edge_length_fac: Input should be greater than 0"),
    (GOOD + "loop: {phase1_solver: NOSUCH}\n", 5, "loop.phase1_solver:"),
])
def test_bad_input_is_one_clear_line_and_writes_nothing(tmp_path, text, where, expected):
    p = write(tmp_path, text)
    check_invalid_run(p, where, expected)
    r = CliRunner().invoke(__import__("singval.cli", fromlist=["app"]).app, ["validate", "--inputs", str(p)])
    assert r.exit_code == 2 and expected.split(":")[0] in r.output


def test_an_open_surface_file_is_refused_before_running(tmp_path):
    # a tetrahedron's surface with one face missing: not closed, so it bounds no volume
    (tmp_path / "open.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\n")
    p = write(tmp_path, GOOD.replace("sphere", "open.obj"))
    o = run_config(p, out=tmp_path / "o", quiet=True)
    assert o.exit_code == 2 and o.message.startswith(f"{p}:2: surface: ") and "not closed" in o.message, o.message
    assert not (tmp_path / "o").exists()
    cfg = load_config(p)  # the model accepts the path (resolved against the config's folder)
    assert cfg.surface == str((tmp_path / "open.obj").resolve())


def test_validate_every_new_config():
    from singval.cli import app

    paths = [str(CONFIGS / f"{n}.yaml") for n in NEW]
    r = CliRunner().invoke(app, ["validate", "--inputs", *paths])
    assert r.exit_code == 0, r.output
    assert r.output.count("OK ") == len(NEW) and "app parameterization" in r.output
    big = {n: load_config(CONFIGS / f"{n}.yaml") for n in NEW}
    assert big["param_bone"].k == 60 and big["param_bone"].balance_steps == 40  # benchmarks/table1.py's settings
    assert big["param_airplane"].k == 20 and big["param_bunny"].k == 40
    assert big["param_bunny"].max_faces == 8000 and big["param_bunny"].edge_length_fac == 0.1  # table1's bunny-s
    assert {c.edge_length_fac for n, c in big.items() if n not in ("param_sphere", "param_bunny")} == {0.05}


def test_sample_names_match_the_app():
    from singval.apps.parameterization import SAMPLES
    from singval.config.models import PARAM_SAMPLES

    assert set(PARAM_SAMPLES) == set(SAMPLES)
