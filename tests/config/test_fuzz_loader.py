"""Fuzzing the config loader (hypothesis): random YAML documents, mutated real configs and random ``--set``
overrides whose keys come from the real schemas. Every outcome is a validated config or one
``ConfigError`` whose message starts with the file name (or ``--set``) — never another exception.

The example counts are modest so ``make test`` stays fast and deterministic (``derandomize``); for a
longer campaign: ``SINGVAL_FUZZ_EXAMPLES=5000 SINGVAL_FUZZ_RANDOM=1 pytest tests/config/test_fuzz_loader.py``.
"""

from __future__ import annotations

import os
import types
import typing
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from singval.config import APP_MODELS, parse_config
from singval.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
SOURCE = "fuzz.yaml"

FUZZ = settings(max_examples=int(os.environ.get("SINGVAL_FUZZ_EXAMPLES", "60")), deadline=None,
                derandomize=not os.environ.get("SINGVAL_FUZZ_RANDOM"),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])


def _types(tp: typing.Any) -> list[typing.Any]:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _types(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        return [t for a in typing.get_args(tp) for t in _types(a)]
    return [tp]


def schema_paths(model: type[BaseModel], prefix: str = "", depth: int = 0) -> list[str]:
    """Dotted key paths of a pydantic model (list items as index 0), walked independently of the loader."""
    out: list[str] = []
    for name, f in model.model_fields.items():
        key = f"{prefix}{f.alias or name}"
        out.append(key)
        if depth > 4:
            continue
        for t in _types(f.annotation):
            if isinstance(t, type) and issubclass(t, BaseModel):
                out += schema_paths(t, key + ".", depth + 1)
            elif typing.get_origin(t) in (list, tuple):
                for a in typing.get_args(t)[:1]:
                    for u in _types(a):
                        if isinstance(u, type) and issubclass(u, BaseModel):
                            out += schema_paths(u, key + ".0.", depth + 1)
                        else:
                            out.append(key + ".0")
    return out


KEYS = sorted({p for m in APP_MODELS for p in schema_paths(m)})

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(["arap", "bcd", "SCS", "CLARABEL", "bar", "x", "auto", "1e309", "-.inf", "~"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                      max_leaves=12)
YAML_CHARS = st.lists(st.sampled_from(list("abk01 .-:[]{},&*!|>'\"#%@`?\n\t\\\u00e9") + ["app: ", "  - ", "mesh:"]),
                      max_size=60).map("".join)


def _dump(v: typing.Any) -> str:
    try:
        return yaml.safe_dump(v, default_flow_style=True).strip().removesuffix("...").strip()
    except yaml.YAMLError:
        return "null"


overrides = st.lists(st.one_of(
    st.builds(lambda k, v: f"{k}={_dump(v)}", st.sampled_from(KEYS), values),
    st.builds(lambda k, v: f"{k}={v}", st.sampled_from(KEYS), YAML_CHARS),
    st.builds(lambda k, i, v: f"{k}.{i}={_dump(v)}", st.sampled_from(KEYS), st.integers(-3, 5), values),
    YAML_CHARS,
), max_size=3)


def _check(text: str, ovs: list[str]) -> None:
    try:
        cfg = parse_config(text, source=SOURCE, base_dir=ROOT / "configs", overrides=ovs)
    except ConfigError as exc:
        msg = str(exc)
        assert msg.startswith((SOURCE, "--set")), msg
        assert "Traceback" not in msg and "\n" not in msg, msg
        assert exc.problems and all(p.startswith((SOURCE, "--set")) for p in exc.problems), exc.problems
    else:
        assert cfg.app in [typing.get_args(m.model_fields["app"].annotation)[0] for m in APP_MODELS]


def test_schema_paths_are_real_keys():
    assert {"app", "mesh.counts", "constraints.0.k", "solver.name", "loop.max_iters"} <= set(KEYS)


@FUZZ
@given(config=st.sampled_from(CONFIGS), ovs=overrides)
def test_real_configs_with_random_overrides(config, ovs):
    _check(config.read_text(), ovs)


@FUZZ
@given(config=st.sampled_from(CONFIGS), key=st.sampled_from(KEYS), value=values, drop=st.booleans(), data=st.data())
def test_mutated_real_configs(config, key, value, drop, data):
    doc = yaml.safe_load(config.read_text())
    cur = doc
    parts = key.split(".")
    for p in parts[:-1]:  # walk as far as the document goes, then set or drop the key there
        nxt = cur.get(p) if isinstance(cur, dict) else (cur[int(p)] if isinstance(cur, list) and p.isdigit()
                                                          and int(p) < len(cur) else None)
        if not isinstance(nxt, (dict, list)):
            break
        cur = nxt
    last = parts[-1]
    if isinstance(cur, dict):
        if drop:
            cur.pop(last, None)
        else:
            cur[last] = value
    elif isinstance(cur, list) and cur:
        cur[data.draw(st.integers(0, len(cur) - 1))] = value
    _check(yaml.safe_dump(doc, sort_keys=False), [])


@FUZZ
@given(text=st.one_of(YAML_CHARS, st.builds(lambda t: "app: deformation\n" + t, YAML_CHARS),
                      st.builds(_dump, values)), ovs=overrides)
def test_random_documents(text, ovs):
    _check(text, ovs)


@pytest.mark.parametrize("text", ["app: deformation\nmesh: &m {generate: bar}\nhandles: [*m, *m]\n",
                                  "!!python/object:os.system ls", "app: !!binary aGVsbG8=", "? [a]\n: 1\n",
                                  "app: deformation\n<<: {mesh: 1}\n", "%YAML 1.1\n---\napp: x\n...\n---\napp: y\n"])
def test_awkward_documents(text):
    _check(text, [])
