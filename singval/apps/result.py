"""What the mesh applications return: the final map, its certificate, and the iteration history."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from singval.display import facts_html, facts_repr
from singval.metrics import Certificate
from singval.names import RunStatus

__all__ = ["MapResult", "CERTIFIED", "BOUND_VIOLATED"]

CERTIFIED = RunStatus.CERTIFIED
BOUND_VIOLATED = RunStatus.BOUND_VIOLATED


@dataclass
class MapResult:
    """A certified simplicial map.

    Attributes
    ----------
    app : str
    V, T : ndarray, shapes (n, d), (m, d+1)
        Rest mesh.
    U : ndarray, shape (n, d)
        Final vertex positions.
    certificate : Certificate
        From ``numpy.linalg.svd`` of the differentials of ``U`` (see :attr:`bounds`).
    status : str
        ``"certified"`` when every requested bound holds within ``certificate.rtol``
        and no element is flipped, else ``"bound_violated"``.
    objective : float
        Final energy.
    solver, solver_version : str
    iterations : list of dict
        One row per solve: ``phase``, ``objective``, ``max_distortion``, ``flips``, times, solver iterations
        (and ``k`` for eqc).
    extra : dict
        App-specific facts (e.g. the eqc ``k`` sequence, the bsi scale).
    per_element : dict of ndarray (m,)
        Extra cell data for the output mesh (e.g. per-tet Dirichlet energy).
    """

    app: str
    V: NDArray[np.float64]
    T: NDArray[np.int64]
    U: NDArray[np.float64]
    certificate: Certificate
    status: str
    objective: float
    solver: str
    solver_version: str
    iterations: list[dict] = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    per_element: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    total_time: float = 0.0

    @property
    def ok(self) -> bool:
        """Whether the result is certified."""
        return self.status == CERTIFIED

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter."""
        c = self.certificate
        return {
            "app": self.app, "status": self.status, "objective": self.objective, "solver": self.solver,
            "mesh": f"{len(self.V)} vertices, {len(self.T)} elements (d={self.V.shape[1]})",
            "iterations": self.n_main, "max_distortion": float(c.distortion.max()) if c.distortion.size else None,
            "sigma_range": f"[{c.sigma_min.min():.6g}, {c.sigma_max.max():.6g}]" if c.sigma_max.size else None,
            "flips": c.flips, "bounds": c.bounds or None, "worst_violation": c.worst_violation,
            "time": f"{self.total_time:.3g} s",
        }

    @property
    def n_main(self) -> int:
        """Main-phase solves in :attr:`iterations`."""
        return len([r for r in self.iterations if r.get("phase") == "main"])

    def __repr__(self) -> str:
        return facts_repr("MapResult", self.facts())

    def _repr_html_(self) -> str:
        history = [r.get("objective") for r in self.iterations if r.get("phase") == "main"]
        return facts_html(f"singval MapResult ({self.app})", self.facts(), history)

    def summary(self) -> dict:
        """JSON-ready summary (no arrays)."""
        return {
            "app": self.app,
            "status": self.status,
            "objective": self.objective,
            "solver": self.solver,
            "solver_version": self.solver_version,
            "n_vertices": int(len(self.V)),
            "n_elements": int(len(self.T)),
            "iterations": self.n_main,
            "total_time": self.total_time,
            "certificate": self.certificate.summary(),
            "extra": self.extra,
        }
