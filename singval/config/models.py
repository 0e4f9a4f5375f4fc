"""Pydantic models of singval's YAML run files: one model per application, a discriminated union on ``app:``.

The models describe *what* to run (mesh, handles, energy, bounds, solver settings); they do not compute
anything. Each application's model lives in its own module (:mod:`~singval.config.deformation`,
:mod:`~singval.config.quasiconformal`, :mod:`~singval.config.rotations`, :mod:`~singval.config.parameterization`,
:mod:`~singval.config.icp`; shared keys in :mod:`~singval.config.common` and :mod:`~singval.config.mesh`); the
apps' options come from :mod:`singval.options`, so defaults, bounds and docs are declared once. This module
gathers them: :data:`APP_MODELS` and the union :data:`AppConfig` (its JSON schema: :mod:`singval.config.schema`).

Adding an application means adding a module with its model (deriving from :class:`RunConfigBase` or
:class:`MeshAppConfig`, with ``app: Literal["<name>"]``), listing it in :data:`APP_MODELS` and :data:`AppConfig`,
and registering a runner in :mod:`singval.runs.apps`.

Paths (``mesh.file``; ``surface``, ``source`` and ``target`` when they are not sample names) are resolved
against the folder of the config file, which is passed as validation context ``{"base_dir": ...}`` by
:func:`singval.config.load_config`.
"""

from __future__ import annotations

from typing import Annotated, Any, Union

from pydantic import Field

from singval.config.common import (
    Bound,
    CertifySpec,
    Count,
    Finite,
    NonNegative,
    Positive,
    RunConfigBase,
    SolverSpec,
    options_model,
)
from singval.config.deformation import (
    CONSTRAINT_NAMES,
    ENERGY_NAMES,
    ConstraintSpec,
    DeformationConfig,
    DeformationLoopSpec,
)
from singval.config.icp import (
    ICP_DEFORMATIONS,
    ICP_METHODS,
    ICP_SOURCES,
    IcpCorrespondenceSpec,
    IcpDeformationSpec,
    IcpEnclosingSpec,
    NonrigidIcpConfig,
)
from singval.config.mesh import (
    GENERATORS,
    BoxSpec,
    HandleSpec,
    JitterSpec,
    MeshAppConfig,
    MeshSpec,
    TransformSpec,
)
from singval.config.parameterization import PARAM_SAMPLES, ParameterizationConfig, ParamLoopSpec, TetWildSpec
from singval.config.quasiconformal import EqcLoopSpec, QuasiconformalConfig
from singval.config.rotations import (
    QUAT_NORM_TOL,
    ROTATION_MATRIX_TOL,
    EulerSpec,
    KarcherMeanConfig,
    RotationAppConfig,
    RotationCertifySpec,
    RotationExploreConfig,
    RotationGeodesicConfig,
    RotationLoopSpec,
    RotationPairSpec,
    RotationSpec,
)
from singval.options.mesh_apps import Init, LoopOptions

__all__ = [
    "APP_MODELS",
    "CONSTRAINT_NAMES",
    "ENERGY_NAMES",
    "GENERATORS",
    "ICP_DEFORMATIONS",
    "ICP_METHODS",
    "ICP_SOURCES",
    "PARAM_SAMPLES",
    "QUAT_NORM_TOL",
    "ROTATION_MATRIX_TOL",
    "AppConfig",
    "Bound",
    "BoxSpec",
    "CertifySpec",
    "ConstraintSpec",
    "Count",
    "DeformationConfig",
    "DeformationLoopSpec",
    "EqcLoopSpec",
    "EulerSpec",
    "Finite",
    "HandleSpec",
    "IcpCorrespondenceSpec",
    "IcpDeformationSpec",
    "IcpEnclosingSpec",
    "Init",
    "JitterSpec",
    "KarcherMeanConfig",
    "LoopSpec",
    "MeshAppConfig",
    "MeshSpec",
    "NonNegative",
    "NonrigidIcpConfig",
    "ParamLoopSpec",
    "ParameterizationConfig",
    "Positive",
    "QuasiconformalConfig",
    "RotationAppConfig",
    "RotationCertifySpec",
    "RotationExploreConfig",
    "RotationGeodesicConfig",
    "RotationLoopSpec",
    "RotationPairSpec",
    "RotationSpec",
    "RunConfigBase",
    "SolverSpec",
    "TetWildSpec",
    "TransformSpec",
]

_LoopKeys: Any = options_model(LoopOptions, "_LoopKeys", module=__name__)


class LoopSpec(_LoopKeys):
    """Re-anchoring loop limits: ``max_iters`` solves, stop when the objective decreases by <= ``tol``
    (relative; null: matched to the solver)."""


#: Every application model; the union below discriminates on ``app``.
APP_MODELS: tuple[type[RunConfigBase], ...] = (DeformationConfig, QuasiconformalConfig, RotationGeodesicConfig,
                                               KarcherMeanConfig, RotationExploreConfig, ParameterizationConfig,
                                               NonrigidIcpConfig)

AppConfig = Annotated[Union[DeformationConfig, QuasiconformalConfig, RotationGeodesicConfig,  # noqa: UP007
                            KarcherMeanConfig, RotationExploreConfig, ParameterizationConfig, NonrigidIcpConfig],
                      Field(discriminator="app")]
