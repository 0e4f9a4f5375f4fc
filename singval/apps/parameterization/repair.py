"""Phase-I by local repair: make a map satisfy bcd(k) by solving small phase-I problems around its violations.

The starting map onto the cube is good almost everywhere and bad (flipped, or too distorted) in a few
places: near the cube's corners, in protrusions. A global phase-I re-solves the whole mesh many times
(with a conic solver: the structure-exploiting ADMM has none, and its eqc form diverges from flipped
starts, measured). Here every round takes the tets that violate ``σmax/σmin <= k`` (or are flipped),
grows them by ``rings`` vertex rings, and solves :func:`singval.solve`'s phase-I (then a few main
iterations of "stay close to the current map") on that region only, with the vertices it shares with
the rest of the mesh held fixed and the boundary vertices on their cube faces. Tets outside the region
do not move, so after a successful round the whole map meets the bound; a failed region is grown and
tried again (also when the conic solver fails numerically on it).

A starting map with flips and tets distorted by 10³–10⁴ (the bunny's ears, squeezed by the near-conformal
sphere map) is repaired through a ladder of bounds ``k_1 > k_2 > ... > k`` (:func:`k_ladder`): the first
stage only has to unflip tets under a loose bound, and every later stage starts from a flip-free map that
meets the previous, slightly larger bound. Measured on the decimated bunny (4,613 tets): straight at
k = 20 phase-I stalled at total slack 0.048, at k = 40 Clarabel failed numerically; through the default
ladder 400 → 186 → 86 → 40 the stages took 140 s, 7 s, 9 s and 239 s (``benchmarks/table1.py``).
"""

from __future__ import annotations

import logging
import time
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from singval.constraints import bcd, fix_coordinates, positions
from singval.energies import distance_to
from singval.errors import InfeasibleError, SolverError
from singval.iterate import solve
from singval.maps import SimplicialMap
from singval.progressbar import ProgressBar

__all__ = ["k_ladder", "repair", "violating"]

log = logging.getLogger("singval.parameterization")


def _distortion(A: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """``σmax/σmin`` (m,) (inf or nan where degenerate) and ``det > 0`` (m,) of differentials (m, 3, 3)."""
    s = np.linalg.svd(A, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return s[:, 0] / s[:, -1], np.linalg.det(A) > 0


def violating(A: NDArray[np.float64], k: float, margin: float = 1e-3) -> NDArray[np.bool_]:
    """Tets that are flipped or exceed ``k (1 - margin)``, shape (m,), from differentials (m, 3, 3)."""
    dist, pos = _distortion(A)
    return ~pos | ~(dist <= k * (1 - margin))


def k_ladder(A: NDArray[np.float64], k: float, ratio: float = 2.5, top: float = 400.0) -> list[float]:
    """Decreasing bounds ``[k_1, ..., k]`` for repairing a map with differentials ``A`` towards bcd(k).

    Parameters
    ----------
    A : ndarray, shape (m, 3, 3)
        Differentials of the starting map.
    k : float
        Target bound.
    ratio : float
        Largest ratio between successive bounds (``<= 1``: no ladder, ``[k]``).
    top : float
        The first bound is at most ``top`` (with flips it is exactly that: flipped tets meet no bound).

    Returns
    -------
    list of float
        Ends with ``k``; ``[k]`` when the map already meets ``k`` or no ladder is asked for.
    """
    if ratio <= 1:
        return [float(k)]
    dist, pos = _distortion(A)
    worst = float(np.max(dist[pos], initial=1.0))
    first = top if not pos.all() else min(top, worst)
    if first <= k * ratio:
        return [float(k)]
    n = int(np.ceil(np.log(first / k) / np.log(ratio)))
    return [float(v) for v in np.geomspace(first, k, n + 1)[:-1]] + [float(k)]


def _merged(U: NDArray[np.float64], sub_verts: NDArray[np.int64], fmap: SimplicialMap) -> NDArray[np.float64] | None:
    """``U`` (n, 3) with the region's vertices ``sub_verts`` moved to the regional map's positions (None if unset)."""
    if fmap.x.value is None or not np.all(np.isfinite(fmap.x.value)):
        return None
    out = U.copy()
    out[sub_verts] = fmap.U
    return out


def _grow(T: NDArray[np.int64], seed: NDArray[np.bool_], rings: int, n: int) -> NDArray[np.bool_]:
    """Tets within ``rings`` vertex rings of the seed tets."""
    inc = sp.csr_matrix((np.ones(T.size), (np.repeat(np.arange(len(T)), 4), T.ravel())), shape=(len(T), n))
    sel = seed.copy()
    for _ in range(rings):
        verts = np.zeros(n)
        verts[np.unique(T[sel])] = 1.0
        sel = (inc @ verts) > 0
    return sel


def repair(V: NDArray[np.float64], T: NDArray[np.int64], U: NDArray[np.float64], k: float,
           fixed: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]], *,
           solver: str = "CLARABEL", rings: int = 2, max_rings: int = 8, main_iters: int = 3,
           phase1_max_iters: int = 30, margin: float = 1e-3, max_rounds: int = 10,
           ladder_ratio: float = 2.5, ladder_top: float = 400.0, solver_options: dict | None = None,
           progress=None) -> tuple[NDArray[np.float64], dict]:
    """A map meeting bcd(k) everywhere, changed only near the tets of ``U`` that violate it.

    The bound is approached through :func:`k_ladder` (``ladder_ratio``, ``ladder_top``); the stages
    above ``k`` take one main iteration per region, the last one ``main_iters``.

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
        Solver of the regional problems (they need phase-I: a conic solver, or SINGVAL_ADMM's own).
    solver_options : dict, optional
        Options of that solver (e.g. ``{"phase1_solver": "SINGVAL_ADMM"}``).
    rings, max_rings : int
        Initial and largest growth of a region (vertex rings around the violations).
    main_iters, phase1_max_iters : int
        Limits of each regional :func:`singval.solve`.
    margin : float
        Relative room below ``k`` required of the result.
    max_rounds : int
        Most regional solves per stage of the ladder.
    ladder_ratio, ladder_top : float
        See :func:`k_ladder`; ``ladder_ratio <= 1`` repairs straight at ``k``.
    progress : callable, optional
        Called with a dict per regional solve.

    Returns
    -------
    U : ndarray, shape (n, 3)
    info : dict
        ``rounds``, ``region_tets`` (per attempt), ``solves``, ``ladder`` (the bounds of the stages),
        ``stage_times``, ``time``.

    Raises
    ------
    InfeasibleError
        The region grew to ``max_rings`` (or to the whole mesh) and phase-I still failed; ``slack`` is
        the total slack phase-I reached there.
    """
    t0 = time.perf_counter()
    U = np.array(U, dtype=float)
    full = SimplicialMap(V, T)
    ladder = k_ladder(full.differentials(U), k, ladder_ratio, ladder_top)
    info: dict[str, Any] = {"rounds": 0, "region_tets": [], "solves": 0, "ladder": ladder, "stage_times": []}
    if len(ladder) > 1:
        log.info("repair: bounds %s", ", ".join(f"{b:.4g}" for b in ladder))
    with ProgressBar(len(ladder), "phase-I ladder", unit="bound") as bar:  # a tqdm bar in Jupyter
        for stage, bound in enumerate(ladder):
            ts = time.perf_counter()
            last = stage == len(ladder) - 1
            U = _repair_to(full, U, bound, fixed, info, solver=solver, rings=rings, max_rings=max_rings,
                           main_iters=main_iters if last else 1, phase1_max_iters=phase1_max_iters, margin=margin,
                           max_rounds=max_rounds, progress=progress, target=k, solver_options=solver_options)
            info["stage_times"].append(time.perf_counter() - ts)
            bar.update(bound=bound, solves=info["solves"])
    info["time"] = time.perf_counter() - t0
    return U, info


def _repair_to(full: SimplicialMap, U: NDArray[np.float64], k: float, fixed: tuple, info: dict, *, solver: str,
               rings: int, max_rings: int, main_iters: int, phase1_max_iters: int, margin: float, max_rounds: int,
               progress, target: float, solver_options: dict | None = None) -> NDArray[np.float64]:
    """One stage of :func:`repair`: regional solves until ``U`` meets ``k (1 - margin)``."""
    V, T = full.V, full.T
    n = len(V)
    fv, fa, fval = (np.asarray(a) for a in fixed)
    r = rings
    for _ in range(max_rounds):
        bad = violating(full.differentials(U), k, margin)
        if not bad.any():
            return U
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
        prob = cp.Problem(cp.Minimize(distance_to(fmap, fmap.differentials())), cons)
        info["region_tets"].append(int(region.sum()))
        log.info("repair (k %.4g): %d violating tets, region of %d tets (%d rings)", k, int(bad.sum()),
                 int(region.sum()), r)

        def cb(rec, region=region, r=r):  # this round's region
            info["solves"] += 1
            if progress is not None:
                row = rec.to_dict()
                row.update(stage="phase1", phase="repair", solve_phase=row.get("phase"), region_tets=int(region.sum()),
                           region=len(info["region_tets"]) - 1, rings=r, bound=k)
                progress(row)

        try:
            # rescue=False: a rejected regional step goes back to phase-I's point, which is all a repair needs
            solve(prob, solver=solver, max_iters=main_iters, phase1="always", phase1_max_iters=phase1_max_iters,
                  callback=cb, solver_options=solver_options, rescue=False)
        except (InfeasibleError, SolverError) as exc:
            slack = getattr(exc, "slack", None)
            cand = _merged(U, sub_verts, fmap)
            if cand is not None and not violating(full.differentials(cand), k, margin).any():
                # the main problem failed after phase-I, but phase-I's point meets the bound (certified by
                # SVD): that is all a repair needs (measured on the bunny at k = 400: phase-I reached zero
                # slack, then Clarabel called the main problem infeasible)
                log.info("repair (k %.4g): kept phase-I's point (%s)", k, str(exc).split(":")[0])
                U = cand
                info["rounds"] += 1
                continue
            if r >= max_rings or region.all():
                raise InfeasibleError(
                    f"phase-I found no map with conformal distortion <= {k:g} around the {int(bad.sum())} violating "
                    f"tets, even in a region of {int(region.sum())} tets ({r} rings)"
                    + ("" if slack is None else f": total slack {slack:.4g}")
                    + ("" if isinstance(exc, InfeasibleError) else f" ({exc})")
                    + ("." if k == target else f" (a stage on the way to k = {target:g})."),
                    slack=slack) from exc
            log.info("repair (k %.4g): region of %d tets failed (%s); growing it", k, int(region.sum()), exc)
            r += 2
            continue
        merged = _merged(U, sub_verts, fmap)
        if merged is None:  # a solve that returned leaves finite values, so this is a backend's bug
            raise SolverError(f"repair (k {k:g}): the regional solve returned without finite vertex positions",
                              solver=solver)
        U = merged
        info["rounds"] += 1
    left = int(violating(full.differentials(U), k, margin).sum())
    if left == 0:
        return U
    raise InfeasibleError(f"phase-I by local repair did not reach conformal distortion <= {k:g} in {max_rounds} "
                          f"regional solves ({left} tets still violate it).", slack=None)
