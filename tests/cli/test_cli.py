"""The ``singval`` command line: validate and run, their messages and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from singval.cli import app, main

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))  # for the shared testkit
from testkit import tiny_deformation  # noqa: E402

TINY = tiny_deformation(counts="3, 2, 2", moved_from=3, angle=30, k=2, max_iters=3)


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


def test_validate_ok_and_all_shipped_configs():
    r = cli("validate", *[str(p) for p in sorted((ROOT / "configs").glob("*.yaml"))])
    assert r.exit_code == 0, r.output
    assert r.output.count("OK ") == len(list((ROOT / "configs").glob("*.yaml")))
    assert "bar_arap_bcd" in r.output and "bcd(2)" in r.output


def test_validate_bad_config_one_line_exit_2(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(TINY.replace("energy: arap", "energy: arap\ncolour: red"))
    r = cli("validate", str(p))
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    assert f"{p}:9: colour: unknown key 'colour'" in lines[0]
    assert "Traceback" not in r.output


def test_validate_with_set(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(TINY)
    assert cli("validate", str(p), "--set", "constraints.0.k=3").exit_code == 0
    r = cli("validate", str(p), "--set", "constraints.0.k=0")
    assert r.exit_code == 2 and "--set constraints.0.k=0" in r.output


def test_run_codes_and_folder(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(TINY)
    out = tmp_path / "out"
    r = cli("run", str(p), "--out", str(out), "--quiet")
    assert r.exit_code == 0, r.output
    assert f"certified: outputs in {out}" in r.output
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "certified" and res["config"]["loop"]["max_iters"] == 3
    # again without --force: refused, untouched
    before = (out / "result.json").read_text()
    r = cli("run", str(p), "--out", str(out))
    assert r.exit_code == 2 and "already exists" in r.output and "--force" in r.output
    assert (out / "result.json").read_text() == before
    # with --force, --solver and --set: replaced
    r = cli("run", str(p), "--out", str(out), "--force", "--solver", "SCS", "--set", "loop.max_iters=2")
    assert r.exit_code == 0, r.output
    res = json.loads((out / "result.json").read_text())
    assert res["solver"]["name"] == "SCS" and res["config"]["solver"]["name"] == "SCS"
    assert res["config"]["loop"]["max_iters"] == 2
    assert res["overrides"] == ["loop.max_iters=2", "solver.name=SCS"]
    assert "main" in r.output  # progress lines (stderr is mixed into the runner's output)


def test_run_bad_config_exit_2_no_folder(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(TINY.replace("energy: arap", "energy: nope"))
    r = cli("run", str(p), "--out", str(tmp_path / "o"))
    assert r.exit_code == 2
    assert f"{p}:8: energy:" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists()
    r = cli("run", str(tmp_path / "missing.yaml"))
    assert r.exit_code == 2 and "no such config file" in r.output


def test_run_infeasible_exit_1(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(TINY.replace("transform: {rotate: [[x, 30]]}", "transform: {translate: [3, 0, 0]}")
                 .replace("{type: bcd, k: 2}", "{type: bi, k: 1.0001}"))
    r = cli("run", str(p), "--out", str(tmp_path / "o"), "-q")
    assert r.exit_code == 1, r.output
    assert json.loads((tmp_path / "o" / "result.json").read_text())["status"] == "infeasible"


def test_main_returns_exit_code(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("app: nope\n")
    assert main(["validate", str(p)]) == 2
    assert main(["validate", str(ROOT / "configs" / "bar_arap_bcd.yaml")]) == 0


def test_python_dash_m_entry_point(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("app: deformation\nmesh: {generate: bar, counts: [3, 2, 2]}\nenergy: arap\nfoo: 1\n")
    r = subprocess.run([sys.executable, "-m", "singval.cli", "validate", str(p)], capture_output=True, text=True,
                       check=False, cwd=ROOT, env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2
    assert r.stdout == ""
    assert r.stderr.strip().count("\n") == 0 and f"{p}:4: foo: unknown key 'foo'" in r.stderr


def test_validate_inputs_builds_mesh_and_handles(tmp_path):
    r = cli("validate", "--inputs", str(ROOT / "configs" / "bar_arap_bcd.yaml"))
    assert r.exit_code == 0, r.output
    assert "135 vertices, 336 elements, fixed: 9 vertices, moved: 9 vertices" in r.output
    p = tmp_path / "c.yaml"
    p.write_text(TINY.replace("box: {min: [3, null, null]}", "box: {min: [9, null, null]}"))
    assert cli("validate", str(p)).exit_code == 0  # schema-valid ...
    r = cli("validate", "--inputs", str(p))  # ... but the box selects nothing
    assert r.exit_code == 2 and f"{p}:5: handles.1 (moved): the selection contains no vertex" in r.output
    assert "no vertex" in r.output
