"""Options of the rotation applications (paper §6.3): geodesics, Karcher means, the Figure 11 grid.

Fields are keywords of :func:`singval.apps.rotations.geodesic`, :func:`~singval.apps.rotations.karcher_mean`
and :func:`~singval.apps.rotations.explore` with the same names and defaults; :class:`RotationLoopOptions`
are loop options passed on to :func:`singval.solve`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from singval.options.spec import option

__all__ = ["EXPLORE", "GEODESIC", "KARCHER", "ROTATION_ATOL", "ROTATION_LOOP", "ExploreOptions", "GeodesicOptions",
           "KarcherOptions", "RotationLoopOptions"]

#: A matrix is a rotation when ``max |RᵀR − I| <= ROTATION_ATOL`` and ``|det R − 1| <= ROTATION_ATOL`` (the
#: rotation apps' input test and the config's ``matrix:`` check).
ROTATION_ATOL = 1e-6


@dataclass(frozen=True)
class GeodesicOptions:
    """Discrete geodesics (eq. 21)."""

    n_segments: int = option(8, "Segments of each path.", ge=1)
    batch: Literal["auto", "joint", "loop"] = option("auto", "Solve several paths jointly (joint), one by one "
                                                             "(loop), or choose (auto).")


@dataclass(frozen=True)
class KarcherOptions:
    """Weighted Karcher mean (eq. 22)."""

    n_links: int | None = option(None, "Segments of each chain to the mean; null: the exact Karcher mean (levels "
                                 "1, 2, ... extrapolated in 1/n^2 until it moves < tol_deg); 5: the paper's.", ge=1)
    tol_deg: float = option(1e-3, "Exact mode (n_links null): stop when the mean moves by less than this (degrees).",
                            gt=0)


@dataclass(frozen=True)
class ExploreOptions:
    """The Figure 11 grid of bilinearly weighted Karcher means."""

    shape: tuple[int, int] = option((5, 5), "Rows and columns of the grid (each >= 2).")
    n_links: int | None = option(4, "Segments of each chain to a cell's mean; null: exact Karcher means.", ge=1)
    tol_deg: float = option(1e-3, "Exact mode (n_links null): each cell's tolerance (degrees).", gt=0)
    warm_start: bool = option(True, "Start each cell from its neighbour's chains.")


@dataclass(frozen=True)
class RotationLoopOptions:
    """Re-anchoring loop limits of the rotation apps. ``None`` keeps the apps' per-solver defaults:
    Clarabel and other interior-point solvers stop when no matrix moves by more than ``step_tol = 1e-6``
    (``tol = 1e-13``); SCS uses singval's own ``tol`` (``singval.solvers.presets``)."""

    max_iters: int = option(100, "Most solves of the re-anchoring loop.", ge=1)
    tol: float | None = option(None, "Relative objective decrease that stops the loop; null: the app's default.",
                               gt=0)
    step_tol: float | None = option(None, "Stop when no matrix moves by more than this; null: the app's default.",
                                    gt=0)


GEODESIC = GeodesicOptions()
KARCHER = KarcherOptions()
EXPLORE = ExploreOptions()
ROTATION_LOOP = RotationLoopOptions()
