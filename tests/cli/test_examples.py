"""``singval examples``: lists and copies the shipped configs, which are the repository's ``configs/``."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from singval.cli import app
from singval.cli.package_commands import example_configs, examples_dir

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.name for p in (ROOT / "configs").glob("*.yaml"))


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


def test_the_package_examples_are_the_repository_configs():
    # one source of truth: singval/data/examples is configs/ (a link in the repository)
    assert examples_dir().resolve() == (ROOT / "configs").resolve()
    assert [p.name for p in example_configs()] == SHIPPED and len(SHIPPED) >= 20


def test_examples_lists_every_config_with_its_app():
    r = cli("examples")
    assert r.exit_code == 0, r.output
    lines = {ln.split()[0]: ln.split()[1] for ln in r.output.splitlines()[: len(SHIPPED)]}
    assert sorted(f"{k}.yaml" for k in lines) == SHIPPED
    assert lines["bar_arap_bcd"] == "deformation" and lines["param_sphere"] == "parameterization"
    assert lines["karcher_mean"] == "karcher_mean" and f"{len(SHIPPED)} configs" in r.output


def test_examples_copy_then_refuse_to_overwrite(tmp_path: Path):
    dest = tmp_path / "a" / "b"
    r = cli("examples", "--copy", str(dest))
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in dest.glob("*.yaml")) == SHIPPED
    for name in [*SHIPPED, "run.schema.json"]:
        assert (dest / name).read_bytes() == (ROOT / "configs" / name).read_bytes()
    (dest / "bar_arap.yaml").write_text("edited")
    r = cli("examples", "--copy", str(dest))
    assert r.exit_code == 2 and "already exist" in r.output and "--force" in r.output
    assert (dest / "bar_arap.yaml").read_text() == "edited"  # nothing overwritten
    r = cli("examples", "--copy", str(dest), "--force")
    assert r.exit_code == 0
    assert (dest / "bar_arap.yaml").read_bytes() == (ROOT / "configs" / "bar_arap.yaml").read_bytes()
    (tmp_path / "file").write_text("x")
    r = cli("examples", "--copy", str(tmp_path / "file"))
    assert r.exit_code == 2 and "not a folder" in r.output
