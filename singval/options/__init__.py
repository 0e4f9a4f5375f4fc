"""Every application's options, declared once (numerics-free: standard library and :mod:`singval.names`).

One frozen dataclass per group of options (:func:`singval.options.spec.option` fields: default, doc, bounds).
The apps read their keyword defaults from these, the config layer builds its pydantic models (hence the YAML
schema, ``singval validate`` and ``--set``) from them, and the runner passes a config's values back with
:func:`~singval.options.spec.call_kwargs`. ``tests/options/test_option_defaults.py`` checks that the three
agree, default by default.
"""

from singval.options.common import CERTIFY, SOLVER, CertifyOptions, SolverOptions
from singval.options.icp import (
    CORRESPONDENCE,
    ENCLOSING,
    ICP,
    PAIR,
    SOURCE_FACES,
    CorrespondenceOptions,
    EnclosingOptions,
    IcpOptions,
    PairOptions,
)
from singval.options.mesh_apps import (
    DEFORMATION,
    DEFORMATION_LOOP,
    EQC,
    EQC_LOOP,
    DeformationLoopOptions,
    DeformationOptions,
    EqcLoopOptions,
    QuasiconformalOptions,
)
from singval.options.parameterization import PARAM, PARAM_LOOP, ParamLoopOptions, ParamOptions, TetWildOptions
from singval.options.rotations import (
    EXPLORE,
    GEODESIC,
    KARCHER,
    ROTATION_ATOL,
    ROTATION_LOOP,
    ExploreOptions,
    GeodesicOptions,
    KarcherOptions,
    RotationLoopOptions,
)
from singval.options.spec import call_kwargs, check_bounds, defaults, option

__all__ = [
    "CERTIFY", "CORRESPONDENCE", "DEFORMATION", "DEFORMATION_LOOP", "ENCLOSING", "EQC", "EQC_LOOP", "EXPLORE",
    "GEODESIC", "ICP", "KARCHER", "PAIR", "PARAM", "PARAM_LOOP", "ROTATION_ATOL", "ROTATION_LOOP", "SOLVER",
    "SOURCE_FACES", "CertifyOptions", "CorrespondenceOptions", "DeformationLoopOptions", "DeformationOptions",
    "EnclosingOptions", "EqcLoopOptions", "ExploreOptions", "GeodesicOptions", "IcpOptions", "KarcherOptions",
    "PairOptions", "ParamLoopOptions", "ParamOptions", "QuasiconformalOptions", "RotationLoopOptions",
    "SolverOptions", "TetWildOptions", "call_kwargs", "check_bounds", "defaults", "option",
]
