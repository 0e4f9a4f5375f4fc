"""Run configs: pydantic models of the YAML files (one discriminated union on ``app:``) and their loader.

This layer knows the schema, not the numerics: it never imports CVXPY or the apps. The apps' options (defaults,
bounds, docs) come from :mod:`singval.options`; :mod:`singval.config.schema` gives the JSON schema.

>>> from singval.config import load_config
>>> cfg = load_config("configs/bar_arap_bcd.yaml", overrides=["constraints.0.k=3"])  # doctest: +SKIP
"""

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
