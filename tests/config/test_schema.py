"""The committed JSON Schema (configs/run.schema.json) is the models' schema, every shipped config points
at it on its first line, and it accepts every shipped config and rejects what the models reject."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
import yaml
from typer.testing import CliRunner

from singval.cli import app
from singval.config import load_config
from singval.config.schema import SCHEMA_FILE_NAME, app_models, run_schema, schema_text
from singval.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "configs" / SCHEMA_FILE_NAME
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
MODELINE = f"# yaml-language-server: $schema={SCHEMA_FILE_NAME}"
REGENERATE = "regenerate it with: .venv/bin/singval schema > configs/run.schema.json"


def test_committed_schema_equals_the_models_schema():
    assert SCHEMA.read_text(encoding="utf-8") == schema_text(), f"{SCHEMA} is out of date; {REGENERATE}"


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_config_first_line_points_at_the_schema(path: Path):
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first == MODELINE, f"{path.name}: first line must be {MODELINE!r} (editors find the schema by it)"
    assert (path.parent / SCHEMA_FILE_NAME).is_file()  # the path is relative to the config's folder


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_schema_accepts_every_shipped_config(path: Path):
    validator = jsonschema.Draft202012Validator(json.loads(SCHEMA.read_text(encoding="utf-8")))
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert [e.message for e in validator.iter_errors(data)] == []
    load_config(path)  # and the models accept it too


def test_schema_rejects_what_the_models_reject(tmp_path: Path):
    validator = jsonschema.Draft202012Validator(run_schema())
    good = yaml.safe_load((ROOT / "configs" / "bar_arap_bcd.yaml").read_text(encoding="utf-8"))
    bad_cases = {
        "unknown key": {**good, "energi": "arap"},
        "bound below 1": {**good, "constraints": [{"type": "bcd", "k": 0.5}]},
        "unknown app": {**good, "app": "deformations"},
        "unknown energy": {**good, "energy": "arapp"},
    }
    for what, data in bad_cases.items():
        assert list(validator.iter_errors(data)), f"schema accepted a config with {what}"
        p = tmp_path / "bad.yaml"
        p.write_text(yaml.safe_dump(data), encoding="utf-8")
        with pytest.raises(ConfigError):
            load_config(p)


def test_schema_command_all_and_per_app():
    r = CliRunner().invoke(app, ["schema"])
    assert r.exit_code == 0 and r.output == schema_text()
    assert {b["$ref"].rsplit("/", 1)[1] for b in json.loads(r.output)["oneOf"]} == {
        m.__name__ for m in app_models().values()}
    r = CliRunner().invoke(app, ["schema", "parameterization"])
    one = json.loads(r.output)
    assert r.exit_code == 0 and one["properties"]["app"]["const"] == "parameterization"
    jsonschema.Draft202012Validator.check_schema(one)
    r = CliRunner().invoke(app, ["schema", "nope"])
    assert r.exit_code == 2 and "unknown app 'nope'" in r.output and "deformation" in r.output
