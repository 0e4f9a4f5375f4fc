"""Options every application shares: the solver, the loop's limits, the certificate."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from singval.names import Preset
from singval.options.spec import option

__all__ = ["CERTIFY", "SOLVER", "CertifyOptions", "SolverOptions"]


@dataclass(frozen=True)
class SolverOptions:
    """Solver backend (``None``: singval's default by problem size), tolerance preset, extra options.

    Python keywords: ``solver``, ``preset`` (the YAML key is ``tolerance``), ``solver_options``.
    """

    name: str | None = option(None, "Solver backend (SCS, CLARABEL, SINGVAL_ADMM, ...); null: singval's default "
                                    "by problem size.", param="solver")
    tolerance: Preset = option(Preset.DEFAULT, "Accuracy preset of the solver: low, default or high.",
                               param="preset")
    options: dict[str, Any] = option(factory=dict, doc="Extra options passed to the solver as they are.",
                                     param="solver_options")


@dataclass(frozen=True)
class CertifyOptions:
    """Relative tolerance of the SVD certificate (Python keyword ``rtol``)."""

    rtol: float = option(1e-4, "Relative tolerance of the numpy-SVD certificate.", param="rtol", gt=0, lt=1)


SOLVER = SolverOptions()
CERTIFY = CertifyOptions()
