"""Config models and loader: clear errors (file, key path, line), --set overrides, shipped configs."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from singval.config import (
    CONSTRAINT_NAMES,
    ENERGY_NAMES,
    DeformationConfig,
    QuasiconformalConfig,
    apply_overrides,
    load_config,
    parse_override,
)
from singval.errors import ConfigError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import check_error_at  # noqa: E402
from testkit import config_error as error_of  # noqa: E402
from testkit import write_config as write  # noqa: E402

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.yaml"))

GOOD = """\
app: deformation
mesh:
  generate: bar
  counts: [4, 2, 2]
handles:
  - name: fixed
    box: {max: [1, null, null]}
  - name: moved
    box: {min: [4, null, null]}
    transform:
      rotate: [[x, 30]]
energy: arap
constraints:
  - {type: bcd, k: 2}
init: aaap
"""


def test_good_config_resolves_defaults(tmp_path):
    cfg = load_config(write(tmp_path, GOOD, "my_run.yaml"))
    assert isinstance(cfg, DeformationConfig)
    assert cfg.name == "my_run"  # default: the file stem
    assert cfg.constraints[0].type == "bcd" and cfg.constraints[0].k == 2.0
    assert cfg.loop.max_iters == 50 and cfg.loop.phase1 == "auto" and cfg.loop.tol is None
    assert cfg.solver.name is None and cfg.solver.tolerance == "default"
    assert cfg.certify.rtol == 1e-4
    assert cfg.handles[1].transform.rotate == [("x", 30.0)]


@pytest.mark.parametrize(
    "old, new, key, line, words",
    [
        ("energy: arap", "energy: arap\nenergyy: 3", "energyy", 13, ["unknown key 'energyy'", "did you mean 'energy'"]),
        ("  counts: [4, 2, 2]", "  counts: [4, two, 2]", "mesh.counts.1", 4, ["valid integer", "'two'"]),
        ("  - {type: bcd, k: 2}", "  - {type: bcd, k: 0.5}", "constraints.0.k", 14,
         ["greater than or equal to 1", "0.5"]),
        ("energy: arap", "energy: arapp", "energy", 12, ["'arap'", "'l1cm'", "'arapp'"]),
        ("app: deformation", "app: deformatoin", "app", 1, ["unknown application 'deformatoin'", "quasiconformal"]),
        ("      rotate: [[x, 30]]", "      rotate: [[x, 30]]\n      scale: 2", "handles.1.transform.scale", 12,
         ["unknown key 'scale'", "rotate"]),
        ("init: aaap", "init: aaap\nloop: {max_iters: 0}", "loop.max_iters", 16, ["greater than or equal to 1"]),
    ],
)
def test_bad_yaml_names_file_key_and_line(tmp_path, old, new, key, line, words):
    assert old in GOOD
    p = write(tmp_path, GOOD.replace(old, new, 1))
    check_error_at(p, error_of(p), line, key, words)


def test_missing_mesh_file_names_the_resolved_path(tmp_path):
    text = GOOD.replace("  generate: bar\n  counts: [4, 2, 2]\n", "  file: meshes/nothere.vtu\n")
    msg = error_of(write(tmp_path, text))
    assert msg.startswith(f"{tmp_path / 'cfg.yaml'}:3: mesh.file: "), msg
    assert str(tmp_path / "meshes" / "nothere.vtu") in msg


def test_mesh_file_relative_to_config_folder(tmp_path):
    from singval.mesh import bar, save

    (tmp_path / "sub").mkdir()
    save(tmp_path / "sub" / "m.vtu", *bar(3, 2, 2))
    text = GOOD.replace("  generate: bar\n  counts: [4, 2, 2]\n", "  file: sub/m.vtu\n")
    other = tmp_path / "elsewhere"
    other.mkdir()
    cfg = load_config(write(tmp_path, text))
    assert cfg.mesh.file == str((tmp_path / "sub" / "m.vtu").resolve())


def test_missing_app_and_required_keys(tmp_path):
    msg = error_of(write(tmp_path, "mesh: {generate: bar, counts: [3, 3, 3]}\n"))
    assert ":1: app: required key is missing" in msg
    msg = error_of(write(tmp_path, "app: deformation\nenergy: arap\n"))
    assert ": mesh: required key is missing" in msg


@pytest.mark.parametrize("mesh, words", [
    ("mesh:\n  generate: bar\n  counts: [4, 2]\n", [":2: mesh: 'counts' needs 3 entries"]),
    ("mesh: {generate: cube, counts: [3, 3, 4]}\n", ["cube needs equal counts", "'bar'"]),
    ("mesh: {generate: bar, counts: [4, 1, 2]}\n", ["mesh.counts.1: Input should be greater than or equal to 2"]),
    ("mesh: {counts: [4, 2, 2]}\n", ["exactly one of 'generate'"]),
])
def test_mesh_section_rules(tmp_path, mesh, words):
    msg = error_of(write(tmp_path, "app: deformation\n" + mesh))
    assert all(w in msg for w in words), msg


def test_handle_rules(tmp_path):
    text = GOOD.replace("    box: {max: [1, null, null]}", "    box: {max: [1, null]}")
    msg = error_of(write(tmp_path, text))
    assert "handles.0.box.max has 2 entries but the mesh is 3D" in msg
    text = GOOD.replace("    box: {max: [1, null, null]}", "    corners: true\n    vertices: [0]")
    msg = error_of(write(tmp_path, text))
    assert ":6: handles.0: a handle needs exactly one of" in msg


def test_duplicate_key_and_syntax_error_lines(tmp_path):
    msg = error_of(write(tmp_path, GOOD + "energy: aaap\n"))
    assert msg.startswith(f"{tmp_path / 'cfg.yaml'}:16: energy: duplicate key (first given on line 12)"), msg
    msg = error_of(write(tmp_path, "app: deformation\nmesh: {generate: bar\nenergy: arap\n"))
    assert "not valid YAML" in msg and re.search(r"cfg\.yaml:\d+:", msg)


def test_missing_config_file(tmp_path):
    msg = error_of(tmp_path / "nope.yaml")
    assert "nope.yaml: no such config file" in msg


def test_several_problems_counted_and_listed(tmp_path):
    p = write(tmp_path, GOOD.replace("energy: arap", "energy: foo").replace("k: 2}", "k: 0}"))
    with pytest.raises(ConfigError) as info:
        load_config(p)
    assert "(+1 more problem)" in str(info.value)
    assert len(info.value.problems) == 2
    assert info.value.problems[0].startswith(f"{p}:12: energy")  # sorted by line
    assert info.value.problems[1].startswith(f"{p}:14: constraints.0.k")


# ------------------------------------------------------------------------------------------ overrides


def test_parse_override_types():
    assert parse_override("constraints.0.k=3").path == ("constraints", 0, "k")
    assert parse_override("constraints.0.k=3").value == 3
    assert parse_override("mesh.counts=[30,5,5]").value == [30, 5, 5]
    assert parse_override("solver.name=SCS").value == "SCS"
    assert parse_override("loop.tol=null").value is None
    assert parse_override("loop.tol=1.0e-5").value == 1e-5
    assert parse_override("early_reset=false").value is False
    assert parse_override("name=a=b").value == "a=b"
    for bad in ("novalue", "=3", "a..b=1", "x=[1,"):
        with pytest.raises(ConfigError):
            parse_override(bad)


def test_overrides_apply_and_validate(tmp_path):
    p = write(tmp_path, GOOD)
    cfg = load_config(p, overrides=["constraints.0.k=3", "mesh.counts=[5,3,3]", "loop.max_iters=7",
                                    "constraints.1={type: bi, k: 1.5}", "solver.options.max_iter=3"])
    assert cfg.constraints[0].k == 3.0 and cfg.constraints[1].type == "bi"
    assert cfg.mesh.counts == [5, 3, 3]
    assert cfg.loop.max_iters == 7  # 'loop' is absent from the file: created
    assert cfg.solver.options == {"max_iter": 3}
    # PyYAML reads 1e-5 (no dot) as a string; the model still takes it as the number
    assert load_config(p, overrides=["loop.tol=1e-5"]).loop.tol == 1e-5


def test_override_errors_name_the_setting(tmp_path):
    p = write(tmp_path, GOOD)
    msg = error_of(p, ["loop.max_itrs=3"])
    assert msg.startswith(f"{p}: --set loop.max_itrs=3: loop.max_itrs: unknown key 'max_itrs'"), msg
    assert "max_iters" in msg
    msg = error_of(p, ["nosuch.key=1"])
    assert "--set nosuch.key=1: nosuch: unknown key 'nosuch'" in msg
    msg = error_of(p, ["constraints.5.k=2"])
    assert "index 5 is out of range; constraints has 1 item(s)" in msg
    msg = error_of(p, ["constraints.0.k=0.5"])
    assert "--set constraints.0.k=0.5: constraints.0.k: Input should be greater than or equal to 1" in msg
    msg = error_of(p, ["energy.x=1"])
    assert "energy is the value 'arap', which has no key 'x'" in msg
    msg = error_of(p, ["handles.x=1"])
    assert "handles is a list; index it with a number" in msg


def test_apply_overrides_does_not_mutate():
    data = {"a": {"b": [1, 2]}}
    out = apply_overrides(data, ["a.b.1=5", "a.c=x"])
    assert out == {"a": {"b": [1, 5], "c": "x"}} and data == {"a": {"b": [1, 2]}}


# ------------------------------------------------------------------------------------------- shipped


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_shipped_config_validates(path):
    cfg = load_config(path)
    assert cfg.name == path.stem


def test_shipped_configs_are_the_required_set():
    names = {p.stem for p in CONFIGS}
    assert {"bar_arap", "bar_arap_bcd", "bar_arap_bsi", "bar_aaap", "bar_aaap_bcd", "bar_lscm", "bar_l1cm", "bar_eqc",
            "cube_eqc", "square_eqc_2d"} <= names


def test_figure_configs_match_setups():
    root = CONFIGS[0].parent
    bcd = load_config(root / "bar_arap_bcd.yaml")
    assert bcd.constraints[0].type == "bcd" and bcd.constraints[0].k == 2 and bcd.init == "aaap"
    assert bcd.mesh.extent == [[1, 1, 1], [30, 5, 5]]
    bsi = load_config(root / "bar_arap_bsi.yaml")
    assert bsi.constraints[0].type == "bsi" and abs(bsi.constraints[0].k ** 2 - 2) < 1e-7  # k = sqrt(C), C = 2
    cube = load_config(root / "cube_eqc.yaml")
    assert isinstance(cube, QuasiconformalConfig) and cube.handles[0].corners
    assert cube.handles[0].transform.jitter.sigma == pytest.approx(0.2 * 15)
    assert load_config(root / "square_eqc_2d.yaml").mesh.dim == 2
    # the paper's grid is one --set away
    assert load_config(root / "bar_arap.yaml", ["mesh.counts=[30,5,5]"]).mesh.counts == [30, 5, 5]


def test_names_match_the_apps():
    from singval.apps.deformation import CONSTRAINT_NAMES as C
    from singval.apps.deformation import ENERGY_NAMES as E

    assert set(ENERGY_NAMES) == set(E)
    assert set(CONSTRAINT_NAMES) == set(C)


def test_config_layer_does_not_import_numerics():
    import subprocess
    import sys

    pkg = str(Path(__file__).resolve().parents[2] / "singval")
    code = ("import sys; sys.modules['singval'] = type(sys)('singval'); "
            f"sys.modules['singval'].__path__ = [{pkg!r}]; import singval.config; "
            "bad = [m for m in sys.modules if m.startswith(('cvxpy', 'singval.apps', 'singval.mesh'))]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr
