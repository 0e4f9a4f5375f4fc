"""Run configs: pydantic models of the YAML files (one discriminated union on ``app:``) and their loader.

This layer knows the schema, not the numerics: it never imports CVXPY or the apps. The apps' options (defaults,
bounds, docs) come from :mod:`singval.options`; :mod:`singval.config.schema` gives the JSON schema.

>>> from singval.config import load_config
>>> cfg = load_config("configs/bar_arap_bcd.yaml", overrides=["constraints.0.k=3"])  # doctest: +SKIP
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what type checkers and the docs read; at run time __getattr__ loads them
    from singval.config.loader import (
        Override,
        app_names,
        apply_overrides,
        config_dict,
        key_lines,
        load_config,
        parse_config,
        parse_override,
    )
    from singval.config.models import (
        APP_MODELS,
        CONSTRAINT_NAMES,
        ENERGY_NAMES,
        GENERATORS,
        AppConfig,
        BoxSpec,
        CertifySpec,
        ConstraintSpec,
        DeformationConfig,
        HandleSpec,
        JitterSpec,
        MeshAppConfig,
        MeshSpec,
        NonrigidIcpConfig,
        ParameterizationConfig,
        QuasiconformalConfig,
        RunConfigBase,
        SolverSpec,
        TransformSpec,
    )

__all__ = [
    "APP_MODELS", "CONSTRAINT_NAMES", "ENERGY_NAMES", "GENERATORS", "AppConfig", "BoxSpec", "CertifySpec",
    "ConstraintSpec", "DeformationConfig", "HandleSpec", "JitterSpec", "MeshAppConfig", "MeshSpec",
    "NonrigidIcpConfig", "Override", "ParameterizationConfig", "QuasiconformalConfig", "RunConfigBase", "SolverSpec",
    "TransformSpec", "app_names", "apply_overrides", "config_dict", "key_lines", "load_config",
    "parse_config", "parse_override",
]

#: the names of :mod:`singval.config.loader`; every other public name is a model of :mod:`singval.config.models`
_LOADER = {"Override", "app_names", "apply_overrides", "config_dict", "key_lines", "load_config", "parse_config",
           "parse_override"}


def __getattr__(name: str) -> Any:
    """Load a public name on first use (PEP 562): the models (pydantic, ~0.35 s) only when one is needed, so
    :func:`load_config` refuses a hostile file (size, YAML limits) before they are imported."""
    if name not in __all__:
        raise AttributeError(f"module 'singval.config' has no attribute {name!r}")
    module = importlib.import_module("singval.config.loader" if name in _LOADER else "singval.config.models")
    value = getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
