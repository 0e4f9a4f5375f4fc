"""Input limits of the config loader: alias bombs, deep nesting, huge and non-regular files are refused
with one line naming the limit, by every command that reads configs (run, validate, batch, compare)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from singval.cli import app
from singval.config import limits as L
from singval.config import load_config, parse_config
from singval.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
BAR = ROOT / "configs" / "bar_arap_bcd.yaml"


def bomb_text(levels: int = 9) -> str:
    """The 'billion laughs' document of the issue: each level a list of nine aliases to the previous one."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines + ["app: deformation"]) + "\n"


def expanded_values(levels: int) -> int:
    """Independent count of the values of bomb_text(levels)'s level levels-1: n_0 = 10, n_i = 1 + 9 n_{i-1}."""
    n = 10
    for _ in range(1, levels):
        n = 1 + 9 * n
    return n


@pytest.fixture
def bomb(tmp_path) -> Path:
    p = tmp_path / "bomb.yaml"
    p.write_text(bomb_text())
    return p


@pytest.mark.parametrize("command", ["run", "validate", "batch", "compare"])
def test_alias_bomb_refused_by_every_command(bomb, tmp_path, command):
    args = [command, str(bomb)] + ([] if command == "validate" else ["--out", str(tmp_path / "o")])
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.output
    assert f"{bomb}:" in lines[0] and "MAX_VALUES" in lines[0] and str(L.MAX_VALUES) in lines[0]
    assert not (tmp_path / "o").exists()


def test_limit_is_where_the_expansion_crosses_it():
    # the first level whose expansion exceeds MAX_VALUES is named by its line (level i is on line i + 1)
    first = next(i for i in range(10) if expanded_values(i + 1) > L.MAX_VALUES)
    with pytest.raises(ConfigError, match=rf"^bomb:{first + 1}: .*MAX_VALUES"):
        parse_config(bomb_text(), source="bomb")
    # one level fewer than the crossing level loads fine (then fails validation on the unknown keys only)
    small = bomb_text(first)
    assert len(yaml.safe_load(small)[f"a{first - 1}"]) == 9
    with pytest.raises(ConfigError) as info:
        parse_config(small, source="small")
    problems = info.value.problems
    assert any("a0: unknown key 'a0'" in p for p in problems) and not any("MAX_" in p for p in problems)


@pytest.mark.parametrize(("text", "limit"), [
    ("app: deformation\nx: " + "[" * (L.MAX_DEPTH + 5) + "]" * (L.MAX_DEPTH + 5) + "\n", "MAX_DEPTH"),
    ("app: deformation\n" + "".join("  " * i + f"k{i}:\n" for i in range(L.MAX_DEPTH + 2)) + "\n", "MAX_DEPTH"),
    ("app: deformation\na: &a 1\nb: [" + ", ".join(["*a"] * (L.MAX_ALIASES + 1)) + "]\n", "MAX_ALIASES"),
    ("app: deformation\nx: &d [[[[[[[[1]]]]]]]]\n" + "".join(f"y{i}: &d{i} [*{'d' if i == 0 else f'd{i - 1}'}]\n"
                                                            for i in range(L.MAX_DEPTH)), "MAX_DEPTH"),
])
def test_depth_and_alias_limits(text, limit):
    with pytest.raises(ConfigError, match=limit):
        parse_config(text, source="c.yaml")


def test_recursive_alias_refused():
    data = yaml.safe_load("x: &a [*a]")
    assert data["x"][0] is data["x"]  # PyYAML builds the cycle; walking it would never end
    with pytest.raises(ConfigError, match="refers to itself"):
        parse_config("app: deformation\nx: &a [*a]\n", source="c.yaml")


def test_file_size_and_kind(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text(BAR.read_text() + "#" * L.MAX_BYTES + "\n")
    with pytest.raises(ConfigError, match=rf"{big}: the config is \d+ bytes, over .*MAX_BYTES"):
        load_config(big)
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        load_config(fifo)  # would block forever if it were read
    with pytest.raises(ConfigError, match="not a regular file"):
        load_config("/dev/zero")


def test_override_value_is_bounded_too():
    value = "{" + bomb_text().replace("\n", ", ").rstrip(", ") + "}"
    with pytest.raises(ConfigError, match=r"^--set mesh\.counts:\d+: .*MAX_VALUES"):
        load_config(BAR, overrides=[f"mesh.counts={value}"])


def test_shipped_configs_are_far_below_the_limits():
    for p in sorted((ROOT / "configs").glob("*.yaml")):
        L.check_yaml(p.read_text(), str(p))  # no error
        assert p.stat().st_size < L.MAX_BYTES // 100
