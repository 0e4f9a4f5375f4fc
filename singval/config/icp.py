"""Non-rigid ICP with bounded isometric distortion (paper §6.2, Figures 5-9):
:func:`singval.apps.nonrigid_icp.register_surfaces`.

The top-level keys (but ``source``, ``source_faces``, ``target``, ``deformation`` and ``sequence_steps``),
``correspondence``, ``enclosing`` and ``deformation`` are :mod:`singval.options.icp` (defaults, bounds and
docs there)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from singval.config.common import NonNegative, RunConfigBase, enum_literal, options_model, surface_ref
from singval.names import IcpDeformation, IcpMethod, IcpSource, values
from singval.options.icp import SOURCE_FACES, CorrespondenceOptions, EnclosingOptions, IcpOptions, PairOptions

__all__ = ["ICP_DEFORMATIONS", "ICP_METHODS", "ICP_SOURCES", "IcpCorrespondenceSpec", "IcpDeformationSpec",
           "IcpEnclosingSpec", "NonrigidIcpConfig"]

#: Named sources of the non-rigid ICP pairs (:class:`singval.names.IcpSource`).
ICP_SOURCES = values(IcpSource)
#: Synthetic deformations of the non-rigid ICP pairs (:class:`singval.names.IcpDeformation`).
ICP_DEFORMATIONS = values(IcpDeformation)
#: Methods of :func:`singval.apps.nonrigid_icp.register_surfaces` (:class:`singval.names.IcpMethod`).
ICP_METHODS = values(IcpMethod)

_PairKeys: Any = options_model(PairOptions, "_PairKeys", module=__name__, kind=(
    enum_literal(IcpDeformation), Field(description="The deformation: bend, twist or random.")))
_CorrespondenceKeys: Any = options_model(CorrespondenceOptions, "_CorrespondenceKeys", module=__name__)
_EnclosingKeys: Any = options_model(EnclosingOptions, "_EnclosingKeys", module=__name__)


class IcpDeformationSpec(_PairKeys):
    __doc__ = PairOptions.__doc__


class IcpCorrespondenceSpec(_CorrespondenceKeys):
    """Pairing, rejection and weights (``nonrigid_icp.CorrespondenceOptions``, same keys and defaults)."""


class IcpEnclosingSpec(_EnclosingKeys):
    __doc__ = EnclosingOptions.__doc__

_AmbergStep = Annotated[list[NonNegative], Field(min_length=4, max_length=4)]
_IcpKeys: Any = options_model(
    IcpOptions, "_IcpKeys", base=RunConfigBase, module=__name__,
    amberg_steps=(list[_AmbergStep] | None, Field(None, description=IcpOptions.__dataclass_fields__[
        "amberg_steps"].metadata["doc"])))


class NonrigidIcpConfig(_IcpKeys):
    """Non-rigid ICP with bounded isometric distortion (paper §6.2, Figures 5–9):
    :func:`singval.apps.nonrigid_icp.register_surfaces`.

    ``source``: a sample (:data:`ICP_SOURCES`, decimated to ``source_faces`` triangles) or a surface file.
    The target is either ``deformation`` (a synthetic target made from the source, with ground truth) or
    ``target`` (a surface file or sample; no ground truth). ``method``: ``bsi`` (k⁽ⁿ⁾ = 1 + nΔ up to
    ``k_max``), ``baseline`` (decreasing arap weight ``lambda_r_max / delta_rⁿ`` down to ``lambda_r_min``)
    or ``amberg`` (trimesh). Every method is certified against bsi(``k_max``) without flips.
    """

    app: Literal["nonrigid_icp"]
    source: str
    source_faces: Annotated[int, Field(ge=0)] = SOURCE_FACES
    target: str | None = None
    deformation: IcpDeformationSpec | None = None
    correspondence: IcpCorrespondenceSpec = Field(default_factory=IcpCorrespondenceSpec)
    enclosing: IcpEnclosingSpec = Field(default_factory=IcpEnclosingSpec)
    sequence_steps: Annotated[int, Field(ge=2)] = 6

    @field_validator("source", "target")
    @classmethod
    def _surfaces(cls, v: str | None, info: ValidationInfo) -> str | None:
        return None if v is None else surface_ref(v, info, ICP_SOURCES)

    @field_validator("k_max")
    @classmethod
    def _k_max(cls, v: float) -> float:
        if v < 1:
            raise ValueError(f"k_max must be >= 1 (it bounds σmax/s and s/σmin); got {v:g}")
        if v == 1:
            raise ValueError("k_max = 1 allows only global similarities, which the rigid alignment already gives; "
                             "use k_max > 1 (e.g. 1.5)")
        return v

    @model_validator(mode="after")
    def _one_target(self) -> NonrigidIcpConfig:
        if (self.target is None) == (self.deformation is None):
            raise ValueError("give exactly one of 'target' (a surface file or sample) or 'deformation' (a synthetic "
                             "target made from the source, e.g. {kind: bend, seed: 0})"
                             + ("; got both" if self.target is not None else ""))
        if self.lambda_r_min > self.lambda_r_max:
            raise ValueError(f"lambda_r_min ({self.lambda_r_min:g}) must not exceed lambda_r_max "
                             f"({self.lambda_r_max:g})")
        if self.amberg_steps is not None and self.method != "amberg":
            raise ValueError("'amberg_steps' only applies to method: amberg")
        return self
