"""``IcpResult``: a registration of a source surface to a target (what :func:`register_surfaces` returns)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from singval.apps.nonrigid_icp.enclosing import Embedding, embed
from singval.apps.nonrigid_icp.measures import IsometricDistortion
from singval.apps.nonrigid_icp.rigid import Similarity
from singval.apps.result import MapResult
from singval.display import facts_html, facts_repr

__all__ = ["IcpResult"]


@dataclass
class IcpResult:
    """A registration of a source surface to a target.

    All positions are in the target's coordinates, except the rest mesh ``map.V`` and the
    source, which are in the source's.

    Attributes
    ----------
    method : str
        ``"bsi"``, ``"baseline"`` or ``"amberg"``.
    source : (ndarray (ns, 3), ndarray (ks, 3))
        The source surface (used vertices only).
    target : (ndarray (nt, 3), ndarray (kt, 3))
    deformed : ndarray, shape (ns, 3)
        ``Φ(S)``: the registered source vertices (faces as the source's).
    map : MapResult
        The volumetric map of the enclosing mesh: rest ``V`` (n, 3), ``T`` (m, 4), deformed
        ``U`` (n, 3), its SVD certificate against bsi(``k_max``) with orientation
        (``status`` ``"certified"`` or ``"bound_violated"``), the solves in ``iterations``.
    distortion : IsometricDistortion
        Per-tet isometric distortion (best global scale) and flips of ``map``.
    history : list of dict
        One row per outer iteration (0 = after the rigid alignment): ``fit_rms`` (target →
        Φ(S) RMS distance, target units), ``fit_rms_source``, ``max_distortion``,
        ``mean_distortion``, ``flips``, ``k`` (bsi) or ``lambda_r`` (baseline), times.
    sequence : list of ndarray (ns, 3)
        ``Φ⁽ⁿ⁾(S)`` for every history row (Figure 9's strip).
    map_sequence : list of ndarray (n, 3)
        ``U⁽ⁿ⁾`` for every history row.
    rigid : Similarity
        The initial alignment (source → target).
    embedding : Embedding
        Source vertices in the rest mesh (``deformed = embedding.B @ map.U``).
    k_max : float
    params : dict
        The arguments of the run.
    total_time : float
    """

    method: str
    source: tuple[NDArray[np.float64], NDArray[np.int64]]
    target: tuple[NDArray[np.float64], NDArray[np.int64]]
    deformed: NDArray[np.float64]
    map: MapResult
    distortion: IsometricDistortion
    history: list[dict]
    sequence: list[NDArray[np.float64]]
    map_sequence: list[NDArray[np.float64]]
    rigid: Similarity
    embedding: Embedding
    k_max: float
    params: dict = field(default_factory=dict)
    total_time: float = 0.0
    _face_tets: NDArray[np.int64] | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def face_tets(self) -> NDArray[np.int64]:
        """The tet of the rest mesh ``map.V`` holding each source triangle's rest centroid, shape (ks,) (cached)."""
        if self._face_tets is None:
            SV, SF = self.source
            self._face_tets = embed(self.map.V, self.map.T, SV[SF].mean(axis=1)).tets
        return self._face_tets

    @property
    def certified(self) -> bool:
        """Whether the volumetric map satisfies bsi(``k_max``) with no flipped tet (from its final positions)."""
        return self.map.ok

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter."""
        last = self.history[-1] if self.history else {}
        return {"method": self.method, "status": self.map.status, "k_max": self.k_max,
                "max_distortion": self.distortion.max, "flips": self.distortion.flips,
                "fit_rms": last.get("fit_rms"), "iterations": len(self.history) - 1,
                "mesh": f"{len(self.map.V)} vertices, {len(self.map.T)} tets", "solver": self.map.solver,
                "time": f"{self.total_time:.3g} s"}

    def __repr__(self) -> str:
        return facts_repr("IcpResult", self.facts())

    def _repr_html_(self) -> str:
        return facts_html("singval IcpResult", self.facts(), [h.get("fit_rms") for h in self.history], "fit RMS")

    def summary(self) -> dict:
        """JSON-ready scalars."""
        last = self.history[-1] if self.history else {}
        return {"method": self.method, "certified": self.certified, "max_distortion": self.distortion.max,
                "mean_distortion": self.distortion.mean, "flips": self.distortion.flips,
                "fit_rms": last.get("fit_rms"), "fit_rms_source": last.get("fit_rms_source"),
                "k_max": self.k_max, "n_tets": int(len(self.map.T)), "n_vertices": int(len(self.map.V)),
                "iterations": len(self.history) - 1, "solver": self.map.solver, "total_time": self.total_time,
                "params": self.params}

    def render(self, path: str | os.PathLike, **kwargs) -> os.PathLike:
        """Source, deformed source and target, coloured by isometric distortion (Figure 5/7 style).

        See :func:`singval.apps.nonrigid_icp.figures.render_registration`.
        """
        from singval.apps.nonrigid_icp.figures import render_registration

        return render_registration(self, path, **kwargs)

    def render_sequence(self, path: str | os.PathLike, **kwargs) -> os.PathLike:
        """The deformation sequence strip (Figure 9 style); see :func:`~.figures.render_sequence`."""
        from singval.apps.nonrigid_icp.figures import render_sequence

        return render_sequence(self, path, **kwargs)
