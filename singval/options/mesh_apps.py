"""Options of the mesh applications: deformation (paper §6.1, Figure 2) and extremal quasiconformal maps
(eq. 15, Figures 1 and 4). Their fields are keywords of :func:`singval.apps.deformation.deform` and
:func:`singval.apps.quasiconformal.extremal_quasiconformal` with the same names and defaults."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from singval.names import Energy, Phase1Mode
from singval.options.spec import option

__all__ = ["DEFORMATION", "DEFORMATION_LOOP", "EQC", "EQC_LOOP", "DeformationLoopOptions", "DeformationOptions",
           "EqcLoopOptions", "Init", "LoopOptions", "QuasiconformalOptions"]

#: Starting maps of the mesh apps.
Init = Literal["rest", "aaap", "arap"]


@dataclass(frozen=True)
class DeformationOptions:
    """Energy and starting map of a bounded-distortion deformation."""

    energy: Energy = option(Energy.ARAP, "Energy to minimise: arap, aaap, dirichlet, lscm or l1cm.")
    init: Init = option("rest", "Starting map: rest, aaap or arap (the anchors start at its polar rotations).")


@dataclass(frozen=True)
class LoopOptions:
    """Re-anchoring loop limits: ``max_iters`` solves, stop when the objective decreases by <= ``tol``."""

    max_iters: int = option(50, "Most solves of the re-anchoring loop.", ge=1)
    tol: float | None = option(None, "Stop when the objective decreases by at most this (relative); null: matched "
                                     "to the solver.", gt=0)


@dataclass(frozen=True)
class DeformationLoopOptions(LoopOptions):
    """Re-anchoring loop limits of a deformation, and when to run phase-I."""

    phase1: Phase1Mode = option(Phase1Mode.AUTO, "When to run phase-I (slack repair of infeasible first anchors): "
                                                 "auto, always or never.")


@dataclass(frozen=True)
class QuasiconformalOptions:
    """The ``k`` schedule of the extremal quasiconformal map."""

    k0: float = option(50.0, "Initial distortion bound (the paper uses 50).", ge=1)
    k_tol: float = option(1e-2, "Stop when k decreases by at most this.", gt=0)
    max_outer: int = option(30, "Most k steps.", ge=1)
    energy_budget: float = option(10.0, "Allowed Dirichlet energy as a multiple of the least one meeting the "
                                         "handles (bounds the scale of eq. 15).", gt=1)
    early_reset: bool = option(True, "Reset k as soon as a solve certifies a lower distortion.")
    init: Init = option("rest", "Starting map: rest, aaap or arap.")


@dataclass(frozen=True)
class EqcLoopOptions(LoopOptions):
    """Loop limits of each ``k`` step."""

    max_iters: int = option(30, "Most solves per k step.", ge=1)


DEFORMATION = DeformationOptions()
DEFORMATION_LOOP = DeformationLoopOptions()
EQC = QuasiconformalOptions()
EQC_LOOP = EqcLoopOptions()
