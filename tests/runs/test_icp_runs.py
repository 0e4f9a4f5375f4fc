"""The non-rigid ICP app through ``singval run``: the small shipped config end to end, the saved volumetric map
checked by numpy SVD from ``mesh.vtu`` against bsi(k_max), fit / correspondence / Hausdorff recomputed from the
saved surfaces (VTK point-to-surface distances) against result.json, a two-file run without ground truth,
bad input, exit 3."""

from __future__ import annotations

import dataclasses
import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from singval.config import load_config
from singval.runs import apps as run_apps
from singval.runs import run_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import check_certified_folder, check_invalid_run  # noqa: E402

pv = pytest.importorskip("pyvista")
meshio = pytest.importorskip("meshio")

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
NEW = ["icp_bone_bend", "icp_cow_twist", "icp_sphere_random"]
FILES = {"result.json", "run.log", "mesh.vtu", "deformed.vtu", "target.vtu", "convergence.png", "registration.png",
         "sequence.png", "sequence.npz", ".singval-run"}
_CAPTURED: dict = {}


@pytest.fixture(scope="module")
def run(tmp_path_factory, run_capturing):
    """configs/icp_sphere_random.yaml, run once (the app's IcpResult is kept for the replay test)."""
    d = tmp_path_factory.mktemp("icp")
    return run_capturing("nonrigid_icp", CONFIGS / "icp_sphere_random.yaml", d / "sphere", _CAPTURED)


def read(path: Path, cell: str):
    m = meshio.read(path)
    return np.asarray(m.points, float), m.cells_dict[cell].astype(np.int64), m


def poly(V: np.ndarray, F: np.ndarray):
    return pv.PolyData(V, np.column_stack([np.full(len(F), 3), F]).ravel())


def distances(P: np.ndarray, V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Exact point-to-surface distances by VTK (vtkImplicitPolyDataDistance)."""
    return np.abs(pv.PolyData(P).compute_implicit_distance(poly(V, F))["implicit_distance"])


def test_sphere_run_certifies_and_writes_the_folder(run):
    o, res = run
    check_certified_folder(o, res, "nonrigid_icp", FILES)
    assert res["pictures"] == {"registration": "ok", "sequence": "ok"} and res["notes"] == []
    assert res["solver"]["name"] == "SINGVAL_ADMM" and res["config"]["deformation"]["seed"] == 9
    f = res["facts"]
    assert f["certified"] and f["k_max"] == 1.5 and f["flips"] == 0 and f["ground_truth"]
    # k⁽ⁿ⁾ = 1 + nΔ up to k_max, then extra_iterations more
    ks = [r["k"] for r in res["history"]]
    assert ks == pytest.approx([1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.5, 1.5])
    assert res["iterations"] == f["outer_iterations"] == 7 == len(res["history"]) - 1
    assert res["history"][-1]["fit_rms"] < 0.5 * res["history"][0]["fit_rms"]  # the fit improved on the rigid start
    assert f["correspondence_mean_pct"] < f["rigid_correspondence_mean_pct"]
    log = (o.out_dir / "run.log").read_text()
    assert res["headline"] in log and "icp" in log and o.message == f"certified: {res['headline']}"
    import matplotlib.image as mpimg

    for png, panels in (("registration.png", 4), ("sequence.png", 7), ("convergence.png", 0)):
        img = mpimg.imread(o.out_dir / png)
        assert img[..., :3].std() > 0.05 and img.shape[1] > panels * 500, png


def test_sequence_npz_ends_at_the_deformed_source(run):
    """sequence.npz (singval view's ICP slider): one step per history row, the last one deformed.vtu."""
    o, res = run
    P, F, m = read(o.out_dir / "deformed.vtu", "triangle")
    with np.load(o.out_dir / "sequence.npz") as z:
        pos, faces, dist = z["positions"], z["faces"], z["distortion"]
    assert pos.shape == (len(res["history"]), len(P), 3) and np.array_equal(faces, F)
    assert np.allclose(pos[-1], P, atol=1e-5 * np.ptp(P))
    assert np.allclose(dist[-1], m.cell_data["isometric_distortion"][0], rtol=1e-5)


def test_saved_map_meets_bsi_by_numpy_svd_and_result_json_agrees(run):
    o, res = run
    U, T, m = read(o.out_dir / "mesh.vtu", "tetra")
    V = m.point_data["rest"]
    EV, EU = V[T[:, 1:]] - V[T[:, :1]], U[T[:, 1:]] - U[T[:, :1]]
    A = np.transpose(np.linalg.solve(EV, EU), (0, 2, 1))
    s = np.linalg.svd(A, compute_uv=False)
    smax, smin = s[:, 0], s[:, -1]
    iso = np.sqrt(smax.max() / smin.min())  # bsi(k): some s with σmax <= k s and σmin >= s / k
    k = res["facts"]["k_max"]
    assert iso <= k * (1 + 1e-4) and np.all(np.linalg.det(A) > 0)
    assert res["facts"]["max_isometric_distortion"] == pytest.approx(iso, rel=1e-9)
    assert res["certificate"]["max_isometric_distortion"] == pytest.approx(iso, rel=1e-9)
    scale = np.sqrt(smax.max() * smin.min())
    assert res["facts"]["scale"] == pytest.approx(scale, rel=1e-9)
    per = np.maximum(smax / scale, scale / smin)
    np.testing.assert_allclose(m.cell_data_dict["isometric_distortion"]["tetra"], per, rtol=1e-9)
    assert per.max() == pytest.approx(iso, rel=1e-9) and res["facts"]["n_tets"] == len(T)


def test_fit_correspondence_and_hausdorff_match_a_recomputation(run):
    from singval.apps.nonrigid_icp import make_pair

    o, res = run
    f = res["facts"]
    P, SF, dm = read(o.out_dir / "deformed.vtu", "triangle")
    TV, TF, _ = read(o.out_dir / "target.vtu", "triangle")
    cfg = load_config(CONFIGS / "icp_sphere_random.yaml")
    d = cfg.deformation
    pair = make_pair(cfg.source, d.kind, seed=d.seed, strength=d.strength, noise=d.noise, resample=d.resample,
                     missing=d.missing, rotation_deg=d.rotation_deg, translation=d.translation, faces=cfg.source_faces)
    np.testing.assert_allclose(dm.point_data["rest"], pair.source[0], atol=1e-12)  # the same source ...
    np.testing.assert_array_equal(SF, pair.source[1])
    np.testing.assert_allclose(TV, pair.target[0], atol=1e-12)  # ... and the same synthetic target
    # correspondence error against the true images Ψ(p)
    ce = np.linalg.norm(P - pair.truth, axis=1)
    assert f["correspondence_mean"] == pytest.approx(ce.mean(), rel=1e-9)
    assert f["correspondence_max"] == pytest.approx(ce.max(), rel=1e-9)
    assert f["correspondence_observed_mean"] == pytest.approx(ce[pair.observed].mean(), rel=1e-9)
    diag = np.linalg.norm(pair.source[0].max(axis=0) - pair.source[0].min(axis=0))
    assert f["correspondence_mean_pct"] == pytest.approx(100 * ce.mean() / diag, rel=1e-9)
    # fit: RMS distance target -> Φ(S); Hausdorff between the observed part of Φ(S) and the target
    t2s = distances(TV, P, SF)
    assert f["fit_rms"] == pytest.approx(np.sqrt(np.mean(t2s ** 2)), rel=1e-5)
    assert res["history"][-1]["fit_rms"] == pytest.approx(f["fit_rms"], rel=1e-6)
    hd = max(distances(P[pair.observed], TV, TF).max(), t2s.max())
    assert f["hausdorff"] == pytest.approx(hd, rel=1e-5)
    assert f["fit_rms_pct"] < 1.0 and f["correspondence_mean_pct"] < 3.0  # benchmarks/icp.md: 0.20% and 2.2%


def test_a_broken_map_is_bound_violated_exit_3(run, tmp_path, monkeypatch):
    real = run_apps.RUNNERS["nonrigid_icp"]

    def replay(cfg, inputs, progress):  # the app's volumetric map, stretched along x: bsi(1.5) breaks
        r = _CAPTURED["result"]
        return dataclasses.replace(r, map=dataclasses.replace(r.map, U=r.map.U * np.array([3.0, 1.0, 1.0])))

    monkeypatch.setitem(run_apps.RUNNERS, "nonrigid_icp", dataclasses.replace(real, run=replay))
    o = run_config(CONFIGS / "icp_sphere_random.yaml", out=tmp_path / "v", quiet=True)
    assert o.status == "bound_violated" and o.exit_code == 3 and "BOUND VIOLATED" in o.message
    res = json.loads((tmp_path / "v" / "result.json").read_text())
    assert res["exit_code"] == 3 and not res["certificate"]["ok"] and not res["facts"]["certified"]
    assert res["facts"]["max_isometric_distortion"] > 1.5 and any("disagree" in n for n in res["notes"])


def write(folder: Path, text: str, name: str = "i.yaml") -> Path:
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def test_two_surface_files_without_ground_truth(run, tmp_path):
    """source and target as files (from the run above), the baseline method: no correspondence error."""
    o, _ = run
    _, F, m = read(o.out_dir / "deformed.vtu", "triangle")
    meshio.write(tmp_path / "src.obj", meshio.Mesh(m.point_data["rest"], [("triangle", F)]))
    TV, TF, _ = read(o.out_dir / "target.vtu", "triangle")
    meshio.write(tmp_path / "tgt.ply", meshio.Mesh(TV, [("triangle", TF)]))
    p = write(tmp_path, """\
        app: nonrigid_icp
        source: src.obj
        target: tgt.ply
        method: baseline
        n_iterations: 3
        inner_iterations: 1
        enclosing: {max_tets: 300}
        sequence_steps: 3
        """)
    o2 = run_config(p, out=tmp_path / "b", quiet=True)
    assert o2.exit_code in (0, 3) and o2.out_dir is not None, o2.message
    res = json.loads((tmp_path / "b" / "result.json").read_text())
    f = res["facts"]
    assert not f["ground_truth"] and "correspondence_mean" not in f and f["hausdorff_over"] == "all source vertices"
    assert f["method"] == "baseline" and f["outer_iterations"] == 3 and res["history"][1]["lambda_r"] == 1.0
    assert (res["status"] == "certified") == f["certified"] == (f["max_isometric_distortion"] <= 1.5 * (1 + 1e-4)
                                                                and f["flips"] == 0)
    Pb, SFb, _ = read(tmp_path / "b" / "deformed.vtu", "triangle")
    hd = max(distances(Pb, TV, TF).max(), distances(TV, Pb, SFb).max())
    assert f["hausdorff"] == pytest.approx(hd, rel=1e-5)


GOOD = "app: nonrigid_icp\nsource: sphere\ndeformation: {kind: random, seed: 1}\nk_max: 1.5\n"


@pytest.mark.parametrize("text, where, expected", [
    (GOOD.replace("source: sphere", "source: sphre"), 2,
     "source: unknown sample mesh 'sphre' (did you mean 'sphere'?); use one of bone, bunny, cow, sphere"),
    (GOOD.replace("source: sphere", "source: missing/bone.ply"), 2, "source: no such surface file"),
    (GOOD.replace("k_max: 1.5", "k_max: 0.9"), 4, "k_max: k_max must be >= 1"),
    (GOOD.replace("k_max: 1.5", "k_max: 1"), 4, "k_max: k_max = 1 allows only global similarities"),
    (GOOD + "kmax: 2\n", 5, "kmax: unknown key 'kmax' (did you mean 'k_max'?)"),
    (GOOD + "target: bone\n", 1, "give exactly one of 'target' (a surface file or sample) or 'deformation'"),
    (GOOD.replace("kind: random", "kind: bendy"), 3, "deformation.kind: Input should be 'bend', 'twist' or 'random'"),
    (GOOD.replace("{kind: random, seed: 1}", "{seed: 1}"), 3, "deformation.kind: required key is missing"),
    (GOOD + "method: rigid\n", 5, "method: Input should be 'bsi', 'baseline' or 'amberg'"),
    (GOOD + "delta: 0\n", 5, "delta: Input should be greater than 0"),
    (GOOD + "enclosing: {max_tet: 100}\n", 5, "enclosing.max_tet: unknown key 'max_tet' (did you mean 'max_tets'?)"),
])
def test_bad_input_is_one_clear_line_and_writes_nothing(tmp_path, text, where, expected):
    p = write(tmp_path, text)
    check_invalid_run(p, where, expected)


def test_validate_every_new_config():
    from singval.cli import app

    r = CliRunner().invoke(app, ["validate", "--inputs", *[str(CONFIGS / f"{n}.yaml") for n in NEW]])
    assert r.exit_code == 0, r.output
    assert r.output.count("OK ") == len(NEW) and "app nonrigid_icp" in r.output
    cfgs = {n: load_config(CONFIGS / f"{n}.yaml") for n in NEW}
    # benchmarks/icp.py's pairs (seed = the pair's index there) and settings
    assert (cfgs["icp_bone_bend"].deformation.seed, cfgs["icp_cow_twist"].deformation.seed) == (0, 4)
    for n in ("icp_bone_bend", "icp_cow_twist"):
        c = cfgs[n]
        assert (c.k_max, c.delta, c.extra_iterations, c.inner_iterations, c.enclosing.max_tets) == (1.5, 0.05, 5, 2,
                                                                                                  3000)


def test_names_and_options_match_the_app():
    from dataclasses import fields

    from singval.apps.nonrigid_icp import METHODS, CorrespondenceOptions
    from singval.apps.nonrigid_icp.pairs import DEFORMATIONS, SOURCES
    from singval.config.models import (
        ICP_DEFORMATIONS,
        ICP_METHODS,
        ICP_SOURCES,
        IcpCorrespondenceSpec,
    )

    assert set(ICP_SOURCES) == set(SOURCES) and set(ICP_DEFORMATIONS) == set(DEFORMATIONS)
    assert set(ICP_METHODS) == set(METHODS)
    ours = IcpCorrespondenceSpec().model_dump()
    assert ours == {f.name: f.default for f in fields(CorrespondenceOptions)}
