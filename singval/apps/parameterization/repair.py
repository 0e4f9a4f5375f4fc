"""Phase-I by local repair: make a map satisfy bcd(k) by solving small phase-I problems around its violations.

The starting map onto the cube is good almost everywhere and bad (flipped, or too distorted) in a few
places: near the cube's corners, in protrusions. A global phase-I re-solves the whole mesh many times
(with a conic solver: the structure-exploiting ADMM has none, and its eqc form diverges from flipped
starts, measured). Here every round takes the tets that violate ``σmax/σmin <= k`` (or are flipped),
grows them by ``rings`` vertex rings, and solves :func:`singval.solve`'s phase-I (then a few main
iterations of "stay close to the current map") on that region only, with the vertices it shares with
the rest of the mesh held fixed and the boundary vertices on their cube faces. Tets outside the region
do not move, so after a successful round the whole map meets the bound; a failed region is grown and
tried again.
"""

from __future__ import annotations

import logging
import time

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from singval.constraints import bcd, fix_coordinates, positions
from singval.errors import InfeasibleError
from singval.iterate import solve
from singval.maps import SimplicialMap

__all__ = ["repair", "violating"]

log = logging.getLogger("singval.parameterization")


def violating(A: NDArray[np.float64], k: float, margin: float = 1e-3) -> NDArray[np.bool_]:
    """Tets that are flipped or exceed ``k (1 - margin)``, shape (m,), from differentials (m, 3, 3)."""
    s = np.linalg.svd(A, compute_uv=False)
    det = np.linalg.det(A)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (det <= 0) | ~(s[:, 0] / s[:, -1] <= k * (1 - margin))


def _grow(T: NDArray[np.int64], seed: NDArray[np.bool_], rings: int, n: int) -> NDArray[np.bool_]:
    """Tets within ``rings`` vertex rings of the seed tets."""
    inc = sp.csr_matrix((np.ones(T.size), (np.repeat(np.arange(len(T)), 4), T.ravel())), shape=(len(T), n))
    sel = seed.copy()
    for _ in range(rings):
        verts = np.zeros(n)
        verts[np.unique(T[sel])] = 1.0
        sel = (inc @ verts) > 0
    return sel


def _distance(fmap: SimplicialMap, A_ref: NDArray[np.float64]) -> cp.Expression:
    from singval.apps.parameterization.app import distance_to

    return distance_to(fmap, A_ref)


def repair(V: NDArray[np.float64], T: NDArray[np.int64], U: NDArray[np.float64], k: float,
           fixed: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]], *,
           solver: str = "CLARABEL", rings: int = 2, max_rings: int = 8, main_iters: int = 3,
           phase1_max_iters: int = 30, margin: float = 1e-3, max_rounds: int = 10,
           progress=None) -> tuple[NDArray[np.float64], dict]:
    """A map meeting bcd(k) everywhere, changed only near the tets of ``U`` that violate it.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
    U : ndarray, shape (n, 3)
        Starting map (its fixed coordinates already at their values).
    k : float
    fixed : (vertices (c,), axes (c,), values (c,))
        Coordinates held fixed everywhere (boundary vertices on their cube faces).
    solver : str
        Solver of the regional problems (a conic solver: they need phase-I).
    rings, max_rings : int
        Initial and largest growth of a region (vertex rings around the violations).
    main_iters, phase1_max_iters : int
        Limits of each regional :func:`singval.solve`.
    margin : float
        Relative room below ``k`` required of the result.
    max_rounds : int
        Most regional solves.
    progress : callable, optional
        Called with a dict per regional solve.

    Returns
    -------
    U : ndarray, shape (n, 3)
    info : dict
        ``rounds``, ``region_tets`` (per attempt), ``solves``, ``time``.

    Raises
    ------
    InfeasibleError
        The region grew to ``max_rings`` (or to the whole mesh) and phase-I still failed; ``slack`` is
        the total slack phase-I reached there.
    """
    t0 = time.perf_counter()
    n = len(V)
    U = np.array(U, dtype=float)
    fv, fa, fval = (np.asarray(a) for a in fixed)
    info = {"rounds": 0, "region_tets": [], "solves": 0}
    r = rings
    full = SimplicialMap(V, T)
    for _ in range(max_rounds):
        bad = violating(full.differentials(U), k, margin)
        if not bad.any():
            info["time"] = time.perf_counter() - t0
            return U, info
        region = _grow(T, bad, r, n)
        Tr = T[region]
        sub_verts = np.unique(Tr)
        outside = np.zeros(n, dtype=bool)
        outside[np.unique(T[~region])] = True
        interface = sub_verts[outside[sub_verts]]
        local = -np.ones(n, dtype=np.int64)
        local[sub_verts] = np.arange(sub_verts.size)
        fmap = SimplicialMap(V[sub_verts], local[Tr], U0=U[sub_verts])
        keep = np.isin(fv, sub_verts) & ~np.isin(fv, interface)
        cons = bcd(fmap, k * (1 - 2 * margin))  # inside the test's k (1 - margin)
        if interface.size:
            cons += positions(fmap, local[interface], U[interface])
        if keep.any():
            cons += fix_coordinates(fmap, local[fv[keep]], fa[keep], fval[keep])
        prob = cp.Problem(cp.Minimize(_distance(fmap, fmap.differentials())), cons)
        info["region_tets"].append(int(region.sum()))
        log.info("repair: %d violating tets, region of %d tets (%d rings)", int(bad.sum()), int(region.sum()), r)

        def cb(rec):
            info["solves"] += 1
            if progress is not None:
                row = rec.to_dict()
                row.update(stage="phase1", phase="repair", region_tets=int(region.sum()), rings=r)
                progress(row)

        try:
            solve(prob, solver=solver, max_iters=main_iters, phase1="always", phase1_max_iters=phase1_max_iters,
                  callback=cb)
        except InfeasibleError as exc:
            if r >= max_rings or region.all():
                raise InfeasibleError(
                    f"phase-I found no map with conformal distortion <= {k:g} around the {int(bad.sum())} violating "
                    f"tets, even in a region of {int(region.sum())} tets ({r} rings): total slack {exc.slack:.4g}.",
                    slack=exc.slack) from exc
            r += 2
            continue
        U[sub_verts] = fmap.U
        info["rounds"] += 1
    raise InfeasibleError(f"phase-I by local repair did not reach conformal distortion <= {k:g} in {max_rounds} "
                          f"regional solves ({int(violating(full.differentials(U), k, margin).sum())} tets still "
                          "violate it).", slack=None)
