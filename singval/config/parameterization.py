"""Volumetric parameterisation onto a cube (paper §6.1, Figure 3, Table 1):
:func:`singval.apps.parameterization.parameterize`.

The top-level keys (but ``surface`` and ``color_by``), ``loop`` and ``tetwild`` are
:mod:`singval.options.parameterization` (defaults, bounds and docs there)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator

from singval.config.common import RunConfigBase, options_model, surface_ref
from singval.names import ParamSample, values
from singval.options import ParamLoopOptions, ParamOptions, TetWildOptions

__all__ = ["PARAM_SAMPLES", "ParamLoopSpec", "ParameterizationConfig", "TetWildSpec"]

#: Named samples of :func:`singval.apps.parameterization.parameterize` (:class:`singval.names.ParamSample`).
PARAM_SAMPLES = values(ParamSample)

_LoopKeys: Any = options_model(ParamLoopOptions, "_LoopKeys", module=__name__)
_TetWildKeys: Any = options_model(TetWildOptions, "_TetWildKeys", module=__name__)
_ParamKeys: Any = options_model(ParamOptions, "_ParamKeys", base=RunConfigBase, module=__name__)


class ParamLoopSpec(_LoopKeys):
    __doc__ = ParamLoopOptions.__doc__


class TetWildSpec(_TetWildKeys):
    """More fTetWild options (``pytetwild.tetrahedralize``; part of the tet cache key): ``epsilon`` (envelope
    size relative to the bounding box) and ``coarsen``."""

    def options(self) -> dict[str, Any]:
        """The options that are set."""
        return TetWildOptions.options(self)  # type: ignore[arg-type]


class ParameterizationConfig(_ParamKeys):
    """Volumetric parameterisation onto the cube ``[-1/2, 1/2]³`` with conformal distortion <= ``k``
    (paper §6.1, Figure 3, Table 1): :func:`singval.apps.parameterization.parameterize`.

    ``surface``: a sample (:data:`PARAM_SAMPLES`) or a closed genus-0 surface file. ``edge_length_fac``:
    fTetWild's target edge length relative to the bounding-box diagonal (smaller: more tets);
    ``max_faces`` decimates the surface first. ``color_by`` picks the scalars of ``figure3.png``.
    """

    app: Literal["parameterization"]
    surface: str
    tetwild: TetWildSpec = Field(default_factory=TetWildSpec)
    loop: ParamLoopSpec = Field(default_factory=ParamLoopSpec)
    color_by: Literal["distortion", "dirichlet"] = "distortion"

    @field_validator("surface")
    @classmethod
    def _surface(cls, v: str, info: ValidationInfo) -> str:
        return surface_ref(v, info, PARAM_SAMPLES)

    @field_validator("k")
    @classmethod
    def _k(cls, v: float) -> float:
        if v <= 1:
            raise ValueError(f"k must be > 1: no map onto a cube is conformal (k = 1); got {v:g} (Table 1 uses "
                             "4 to 20)")
        return v
