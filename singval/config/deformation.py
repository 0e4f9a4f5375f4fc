"""Bounded-distortion deformation (paper §6.1, Figure 2): :func:`singval.apps.deformation.deform`.

``energy``, ``init`` and the ``loop`` keys are :class:`singval.options.DeformationOptions` and
:class:`~singval.options.DeformationLoopOptions` (defaults, bounds and docs there)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from singval.config.common import Bound, enum_literal, options_model
from singval.config.common import Strict as _Strict
from singval.config.mesh import MeshAppConfig
from singval.names import Constraint, Energy, values
from singval.options import DeformationLoopOptions, DeformationOptions

__all__ = ["CONSTRAINT_NAMES", "ENERGY_NAMES", "ConstraintSpec", "DeformationConfig", "DeformationLoopSpec"]

#: Energies of :func:`singval.apps.deformation.deform` (:class:`singval.names.Energy`).
ENERGY_NAMES = values(Energy)
#: Constraint types of :func:`singval.apps.deformation.deform` (:class:`singval.names.Constraint`).
CONSTRAINT_NAMES = values(Constraint)


class ConstraintSpec(_Strict):
    """A singular-value constraint: ``bi`` (bounded isometric), ``bsi`` (up to global scale), ``bcd``
    (bounded conformal distortion), each with a bound ``k >= 1``."""

    type: enum_literal(Constraint)  # type: ignore[valid-type]
    k: Bound


_LoopKeys: Any = options_model(DeformationLoopOptions, "_LoopKeys", module=__name__)
_DeformationKeys: Any = options_model(DeformationOptions, "_DeformationKeys", base=MeshAppConfig, module=__name__)


class DeformationLoopSpec(_LoopKeys):
    """Loop limits plus when to run phase-I (slack repair of infeasible first anchors)."""


class DeformationConfig(_DeformationKeys):
    """Bounded-distortion deformation (paper §6.1, Figure 2)."""

    app: Literal["deformation"]
    constraints: list[ConstraintSpec] = Field(default_factory=list)
    loop: DeformationLoopSpec = Field(default_factory=DeformationLoopSpec)
