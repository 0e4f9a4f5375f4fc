"""Comparison method: trimesh's ``registration.nricp_amberg`` (Amberg et al. 2007, optimal-step NICP).

It deforms the source *surface* (an affine transform per vertex, stiffness-regularised);
it has no volumetric map. To compare isometric distortion and flips on the same footing,
the enclosing mesh M is given the least-squares map whose embedded source points best
match trimesh's surface, ``min_x ||E x − p_amberg||² / ns + λ_s f_aaap(x)`` (one sparse
solve, the same smoothness weight as the other methods). That induced map is *ours*, not
trimesh's; its distortion says how much volumetric distortion the surface result implies.

Needs the optional dependencies ``trimesh`` and ``rtree`` (``pip install "singval[icp]"``, i.e. trimesh and rtree).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from singval.apps.nonrigid_icp.loops import LoopOutput, Workspace, _row
from singval.errors import SingvalError
from singval.maps import SimplicialMap

__all__ = ["amberg_available", "amberg_loop", "DEFAULT_STEPS"]

#: trimesh's own default schedule (ws smoothness, wl landmarks, wn normals, max_iter).
DEFAULT_STEPS = ((0.01, 10.0, 0.5, 10), (0.02, 5.0, 0.5, 10), (0.03, 2.5, 0.5, 10), (0.01, 0.0, 0.0, 10))


def amberg_available() -> tuple[bool, str]:
    """Whether ``trimesh.registration.nricp_amberg`` can run here (needs trimesh and rtree)."""
    try:
        import rtree  # noqa: F401
        import trimesh
        from trimesh.registration import nricp_amberg  # noqa: F401
    except ImportError as exc:
        return False, f"{exc} (pip install 'singval[icp]')"
    return True, f"trimesh {trimesh.__version__}"


def amberg_loop(ws: Workspace, *, steps: Sequence[Sequence[float]] | None, lambda_s: float,
                progress: Callable[[dict], None] | None) -> LoopOutput:
    """Run ``nricp_amberg`` in the workspace's frame and induce a volumetric map of M per recorded iterate."""
    ok, detail = amberg_available()
    if not ok:
        raise SingvalError(f"method 'amberg' needs trimesh and rtree: {detail}.")
    import trimesh
    from trimesh.registration import nricp_amberg

    t0 = time.perf_counter()
    src = trimesh.Trimesh(ws.SV, ws.SF, process=False)
    tgt = trimesh.Trimesh(ws.TV, ws.TF, process=False)
    records = nricp_amberg(src, tgt, steps=[list(s) for s in (steps or DEFAULT_STEPS)], return_records=True)
    t_reg = time.perf_counter() - t0
    fmap = SimplicialMap(ws.MV, ws.MT)
    E = ws.embedding.operator(3)
    ns = ws.SV.shape[0]
    H = (E.T @ E) / ns + lambda_s * fmap.aaap_hessian
    lu = spla.splu((H + 1e-12 * sp.eye(H.shape[0])).tocsc())

    def induced(P: NDArray) -> NDArray:
        return lu.solve((E.T @ np.asarray(P, dtype=float).ravel()) / ns).reshape(-1, 3)

    out = LoopOutput(U=fmap.V.copy(), solver=f"trimesh.registration.nricp_amberg (trimesh {trimesh.__version__})",
                     solver_version=str(trimesh.__version__))
    recs = [np.asarray(r, dtype=float) for r in (records if isinstance(records, list) else [records])]
    for i, P in enumerate(recs):
        U = fmap.V.copy() if i == 0 else induced(P)
        row = _row(ws, U, i, t0, method="amberg", induced_fit_rms=None)
        row["induced_fit_rms"], row["fit_rms"] = row["fit_rms"], _surface_rms(ws, P)
        row["fit_rms_source"] = _source_rms(ws, P)
        out.history.append(row)
        out.maps.append(U)
        if progress is not None:
            progress(row)
    out.U = out.maps[-1]
    out.solves = [{"outer": i, "phase": "main", "status": "optimal"} for i in range(len(recs) - 1)]
    out.history[-1]["registration_time"] = t_reg
    out.surfaces = recs
    return out


def _surface_rms(ws: Workspace, P: NDArray) -> float:
    """RMS distance target → trimesh's surface."""
    from singval.apps.nonrigid_icp.geometry import closest_points

    return float(np.sqrt(np.mean(closest_points(ws.TV, P, ws.SF).distance ** 2)))


def _source_rms(ws: Workspace, P: NDArray) -> float:
    """RMS distance trimesh's surface → target."""
    from singval.apps.nonrigid_icp.geometry import closest_points

    return float(np.sqrt(np.mean(closest_points(P, ws.TV, ws.TF).distance ** 2)))
