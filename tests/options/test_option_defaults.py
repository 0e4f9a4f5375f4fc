"""One source of truth per option: the apps' keyword defaults, the config models' defaults and the JSON schema's
``default`` all equal the option declared in :mod:`singval.options`, key by key, and no key is declared in only
one of them."""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from enum import StrEnum
from typing import Any

import pytest

from singval import options as O
from singval.config import models as M
from singval.config.schema import run_schema
from singval.options.spec import defaults

SCHEMA = run_schema()


def _plain(v: Any) -> Any:
    """The JSON form of a default (enum -> its string, tuple -> list)."""
    if isinstance(v, StrEnum):
        return v.value
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v


def _schema_props(title: str) -> dict:
    return SCHEMA["$defs"][title]["properties"]


def _ref(prop: dict) -> str:
    """The ``$defs`` title a property points to (``$ref``, or inside ``anyOf`` for optional sections)."""
    for cand in [prop, *prop.get("anyOf", []), *prop.get("allOf", [])]:
        if "$ref" in cand:
            return cand["$ref"].rsplit("/", 1)[-1]
    raise AssertionError(f"no $ref in {prop}")


def _section(model: type, path: tuple[str, ...]) -> tuple[type, str]:
    """The pydantic model and its schema title at ``path`` below ``model``."""
    title = model.__name__
    for key in path:
        title = _ref(_schema_props(title)[key])
        model = model.model_fields[key].annotation
        model = next(a for a in getattr(model, "__args__", (model,)) if a is not type(None))
    return model, title


def _param(f: dataclasses.Field) -> str:
    return f.metadata.get("param") or f.name


# app -> (config model, python function, {config path: options dataclass})
MESH_COMMON = {("solver",): O.SolverOptions, ("certify",): O.CertifyOptions}


def _cases() -> dict[str, tuple[type, Callable, dict[tuple[str, ...], type]]]:
    from singval.apps.deformation import deform
    from singval.apps.nonrigid_icp import register_surfaces
    from singval.apps.parameterization import parameterize
    from singval.apps.quasiconformal import extremal_quasiconformal
    from singval.apps.rotations import explore, geodesic, karcher_mean

    return {
        "deformation": (M.DeformationConfig, deform,
                        {(): O.DeformationOptions, ("loop",): O.DeformationLoopOptions, **MESH_COMMON}),
        "quasiconformal": (M.QuasiconformalConfig, extremal_quasiconformal,
                           {(): O.QuasiconformalOptions, ("loop",): O.EqcLoopOptions, **MESH_COMMON}),
        "parameterization": (M.ParameterizationConfig, parameterize,
                             {(): O.ParamOptions, ("loop",): O.ParamLoopOptions, **MESH_COMMON}),
        "nonrigid_icp": (M.NonrigidIcpConfig, register_surfaces,
                         {(): O.IcpOptions, ("enclosing",): O.EnclosingOptions, **MESH_COMMON}),
        "rotation_geodesic": (M.RotationGeodesicConfig, geodesic, {(): O.GeodesicOptions}),
        "karcher_mean": (M.KarcherMeanConfig, karcher_mean, {(): O.KarcherOptions}),
        "rotation_explore": (M.RotationExploreConfig, explore, {(): O.ExploreOptions}),
    }


#: Keywords whose Python default says "none given" where the config writes an empty value.
NONE_IN_PYTHON = {"solver_options"}
#: Config keys that are not app options (what to run on, how to write it), per model.
CONFIG_ONLY = {
    "DeformationConfig": {"app", "name", "description", "solver", "certify", "mesh", "handles", "constraints",
                          "loop"},
    "QuasiconformalConfig": {"app", "name", "description", "solver", "certify", "mesh", "handles", "loop"},
    "ParameterizationConfig": {"app", "name", "description", "solver", "certify", "surface", "tetwild", "loop",
                               "color_by"},
    "NonrigidIcpConfig": {"app", "name", "description", "solver", "certify", "source", "source_faces", "target",
                          "deformation", "correspondence", "enclosing", "sequence_steps"},
    "RotationGeodesicConfig": {"app", "name", "description", "solver", "certify", "loop", "from_", "to", "pairs"},
    "KarcherMeanConfig": {"app", "name", "description", "solver", "certify", "loop", "rotations", "weights"},
    "RotationExploreConfig": {"app", "name", "description", "solver", "certify", "loop", "corners"},
}


@pytest.mark.parametrize("app", ["deformation", "quasiconformal", "parameterization", "nonrigid_icp",
                                 "rotation_geodesic", "karcher_mean", "rotation_explore"])
def test_python_config_and_schema_defaults_agree(app):
    model, fn, sections = _cases()[app]
    sig = inspect.signature(fn).parameters
    for path, opts in sections.items():
        sub, title = _section(model, path)
        props = _schema_props(title)
        for f in dataclasses.fields(opts):
            want = _plain(defaults(opts)[f.name])
            where = f"{app}: {'.'.join((*path, f.name))}"
            assert _plain(sub.model_fields[f.name].get_default(call_default_factory=True)) == want, where
            assert props[f.name].get("default", "<none>") == want, where
            p = _param(f)
            assert p in sig, f"{where}: not a keyword of {fn.__name__}"
            assert _plain(sig[p].default) == (None if p in NONE_IN_PYTHON else want), f"{fn.__name__}({p}=...)"


@pytest.mark.parametrize("model", [M.DeformationConfig, M.QuasiconformalConfig, M.ParameterizationConfig,
                                   M.NonrigidIcpConfig, M.RotationGeodesicConfig, M.KarcherMeanConfig,
                                   M.RotationExploreConfig])
def test_every_config_key_is_an_option_or_declared_config_only(model):
    app = model.model_fields["app"].annotation.__args__[0]
    _, _, sections = _cases()[app]
    top = {f.name for f in dataclasses.fields(sections[()])}
    assert set(model.model_fields) == top | CONFIG_ONLY[model.__name__]
    assert not top & CONFIG_ONLY[model.__name__]


def test_nested_sections_match_their_options():
    """Sections that are not keyword groups: correspondence, the synthetic pair, tetwild, the rotation loop."""
    from singval.apps.nonrigid_icp import CorrespondenceOptions, make_pair
    from singval.apps.nonrigid_icp.enclosing import enclosing_mesh
    from singval.apps.nonrigid_icp.pairs import load_source
    from singval.apps.rotations import _base

    for model, opts in ((M.IcpCorrespondenceSpec, CorrespondenceOptions), (M.TetWildSpec, O.TetWildOptions),
                        (M.RotationLoopSpec, O.RotationLoopOptions), (M.IcpEnclosingSpec, O.EnclosingOptions)):
        props = _schema_props(model.__name__)
        for name, want in defaults(opts).items():
            assert model.model_fields[name].default == want == props[name]["default"], (model.__name__, name)
    assert set(M.IcpDeformationSpec.model_fields) == {"kind"} | set(defaults(O.PairOptions))
    pair, enc = inspect.signature(make_pair).parameters, inspect.signature(enclosing_mesh).parameters
    for name, want in defaults(O.PairOptions).items():
        assert pair[name].default == want == M.IcpDeformationSpec.model_fields[name].default, name
        assert _schema_props("IcpDeformationSpec")[name]["default"] == want, name
    for name, want in defaults(O.EnclosingOptions).items():
        assert enc[name].default == want, name
    faces = {inspect.signature(load_source).parameters["faces"].default, pair["faces"].default,
             M.NonrigidIcpConfig.model_fields["source_faces"].default, _schema_props("NonrigidIcpConfig")[
                 "source_faces"]["default"]}
    assert faces == {O.SOURCE_FACES}
    assert _base._IPM_LOOP["max_iters"] == _base._FIRST_ORDER_LOOP["max_iters"] == O.ROTATION_LOOP.max_iters


def test_literal_values_come_from_the_shared_names():
    from singval.names import Constraint, Energy, IcpMethod, Phase1Mode, Preset, values

    def enum_of(title: str, key: str) -> list:
        prop = _schema_props(title)[key]
        return next(c["enum"] for c in [prop, *prop.get("anyOf", [])] if "enum" in c)

    assert enum_of("DeformationConfig", "energy") == list(values(Energy))
    assert enum_of("ConstraintSpec", "type") == list(values(Constraint))
    assert enum_of("DeformationLoopSpec", "phase1") == list(values(Phase1Mode))
    assert enum_of("SolverSpec", "tolerance") == list(values(Preset))
    assert enum_of("NonrigidIcpConfig", "method") == list(values(IcpMethod))


def test_a_changed_default_shows_everywhere():
    """The config models are built from the options: a new default reaches the schema and the model."""
    from singval.config.common import options_model

    changed = dataclasses.make_dataclass("Changed", [("k_max", float, dataclasses.field(
        default=2.5, metadata={"doc": "d", "bounds": {"gt": 1}}))])
    model = options_model(changed, "ChangedSpec")
    assert model().k_max == 2.5 and model.model_json_schema()["properties"]["k_max"]["default"] == 2.5
    assert model.model_json_schema()["properties"]["k_max"]["exclusiveMinimum"] == 1
    with pytest.raises(ValueError, match="greater than 1"):
        model(k_max=0.5)
