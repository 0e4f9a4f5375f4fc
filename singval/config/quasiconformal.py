"""Extremal quasiconformal maps (paper eq. 15, Figures 1 and 4):
:func:`singval.apps.quasiconformal.extremal_quasiconformal`.

The top-level keys and ``loop`` are :class:`singval.options.QuasiconformalOptions` and
:class:`~singval.options.EqcLoopOptions` (defaults, bounds and docs there)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from singval.config.common import options_model
from singval.config.mesh import MeshAppConfig
from singval.options import EqcLoopOptions, QuasiconformalOptions

__all__ = ["EqcLoopSpec", "QuasiconformalConfig"]

_LoopKeys: Any = options_model(EqcLoopOptions, "_LoopKeys", module=__name__)
_EqcKeys: Any = options_model(QuasiconformalOptions, "_EqcKeys", base=MeshAppConfig, module=__name__)


class EqcLoopSpec(_LoopKeys):
    """Loop limits of each ``k`` step of the extremal quasiconformal app."""


class QuasiconformalConfig(_EqcKeys):
    """Extremal quasiconformal map (paper eq. 15, Figures 1 and 4)."""

    app: Literal["quasiconformal"]
    loop: EqcLoopSpec = Field(default_factory=EqcLoopSpec)
