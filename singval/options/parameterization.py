"""Options of the volumetric parameterisation onto a cube (paper §6.1, Figure 3, Table 1).

The fields of :class:`ParamOptions` and :class:`ParamLoopOptions` are keywords of
:func:`singval.apps.parameterization.parameterize` with the same names and defaults; :class:`TetWildOptions`
is its ``tetwild_options`` dict.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from singval.options.spec import option

__all__ = ["PARAM", "PARAM_LOOP", "ParamLoopOptions", "ParamOptions", "TetWildOptions"]


@dataclass(frozen=True)
class ParamOptions:
    """Tet mesh, bound and starting map of a parameterisation."""

    edge_length_fac: float = option(0.05, "fTetWild's target edge length relative to the bounding-box diagonal "
                                          "(smaller: more tets).", gt=0, le=1)
    max_faces: int | None = option(None, "Decimate the surface to at most this many triangles first.", ge=100)
    k: float = option(3.0, "Bound on the conformal distortion σmax/σmin of every tet (> 1; Table 1 uses 4 to 20).")
    balance_steps: int = option(0, "Area-balancing steps of the sphere image; 0 keeps it near-conformal.", ge=0)
    init: Literal["asap", "ball", "harmonic"] = option("asap", "Interior of the starting map: asap, ball or "
                                                               "harmonic.")
    cache: bool = option(True, "Reuse a cached tetrahedralisation.")


@dataclass(frozen=True)
class ParamLoopOptions:
    """Re-anchoring limits: ``max_iters`` for ``f_our`` (Dirichlet), ``init_max_iters`` for ``f_init``,
    ``phase1_max_iters`` per regional phase-I (solved with ``phase1_solver``)."""

    max_iters: int = option(20, "Most re-anchoring solves of f_our (Dirichlet).", ge=1)
    init_max_iters: int = option(20, "Most re-anchoring solves of f_init.", ge=1)
    phase1_max_iters: int = option(30, "Most solves of each regional phase-I.", ge=1)
    phase1_solver: str | None = option(None, "Solver of the regional phase-I problems (SINGVAL_ADMM: its own "
                                             "phase-I on every region); null: after SINGVAL_ADMM its automatic "
                                             "choice, else CLARABEL.")
    tol: float | None = option(None, "Relative objective decrease that stops a loop; null: matched to the solver.",
                               gt=0)


@dataclass(frozen=True)
class TetWildOptions:
    """More fTetWild options (``pytetwild.tetrahedralize``; part of the tet cache key). ``None``: fTetWild's own."""

    epsilon: float | None = option(None, "Envelope size relative to the bounding box.", gt=0, lt=1)
    coarsen: bool | None = option(None, "Coarsen the output mesh.")

    def options(self) -> dict:
        """The options that are set (the app's ``tetwild_options``)."""
        return {k: v for k, v in (("epsilon", self.epsilon), ("coarsen", self.coarsen)) if v is not None}


PARAM = ParamOptions()
PARAM_LOOP = ParamLoopOptions()
