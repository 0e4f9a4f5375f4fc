"""Steps 1–3 of the parameterisation: surface → checked, normalised tet mesh → boundary laid on the cube →
starting map (see :mod:`singval.apps.parameterization.app`)."""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from singval.apps.common import harmonic_like_solve
from singval.apps.parameterization.cube import (
    LAYOUT_SNAP,
    CubeBoundary,
    build_cube_boundary,
    sphere_to_cube,
)
from singval.apps.parameterization.sources import (
    SurfaceSource,
    check_genus0,
    decimate,
    load_source,
    normalise,
    tet_mesh,
)
from singval.apps.parameterization.sphere import spherical_embedding
from singval.errors import MeshError, SingvalError
from singval.maps import SimplicialMap
from singval.options import PARAM

__all__ = ["Prepared", "initial_map", "prepare"]

log = logging.getLogger("singval.parameterization")


def _align(S: NDArray[np.float64], V: NDArray[np.float64], F: NDArray[np.int64]) -> tuple[NDArray, NDArray]:
    """Rotate the sphere image so that its directions match the shape's and its axes are principal axes.

    Returns the rotated sphere points (n, 3) and the principal frame ``P`` (3, 3, rows = axes) in
    which the cube is axis-aligned: a rest point ``v`` faces the cube direction ``P v``.
    """
    b = np.unique(F)
    d = V[b] - V[b].mean(axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    M = d.T @ S[b]  # Kabsch: R minimising Σ ||R s - d||²
    U, _, Wt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Wt))])
    R = U @ D @ Wt
    C = V[b] - V[b].mean(axis=0)
    _, Q = np.linalg.eigh(C.T @ C)
    P = Q[:, ::-1].T
    if np.linalg.det(P) < 0:
        P[2] *= -1.0
    return S @ (P @ R).T, P


class Prepared:
    """The mesh and boundary layout of a parameterisation (steps 1–3 of the module docstring).

    Attributes
    ----------
    name : str
    V : ndarray, shape (n, 3)
        Normalised rest positions (unit volume, centred, rotated to principal axes), after refinement.
    T : ndarray, shape (m, 4)
    boundary : CubeBoundary
    U_harmonic : ndarray, shape (n, 3)
    info : dict
        Facts for ``MapResult.extra`` (sizes, times, sphere and boundary statistics).
    """

    def __init__(self, name: str, V: NDArray, T: NDArray, boundary: CubeBoundary, U_harmonic: NDArray, info: dict):
        self.name, self.V, self.T, self.boundary, self.U_harmonic, self.info = name, V, T, boundary, U_harmonic, info


def initial_map(fmap: SimplicialMap, cb: CubeBoundary, mode: str = "asap", asap_iters: int = 30) -> NDArray[np.float64]:
    """The starting map onto the cube, shape (n, 3), with the boundary at ``cb.positions``.

    - ``"harmonic"``: harmonic extension of the boundary positions (one sparse solve).
    - ``"ball"``: harmonic extension of the sphere images into the unit ball, then the radial map
      ball → cube (``r ω ↦ r · cube(ω)``, homogeneous of degree 1: bijective, bounded distortion), plus
      the harmonic extension of the small correction from ``cube(ω)`` to the laid-out positions. The
      cube's edges and corners stay out of the harmonic problem.
    - ``"asap"`` (default): ``"ball"``, then ``asap_iters`` local/global as-similar-as-possible steps with
      the boundary fixed: each tet's target is the similarity ``s_j R_j`` nearest its differential
      (``R_j`` its polar rotation, ``s_j`` the mean singular value), the global step one back-solve with
      the Dirichlet Hessian factorised once. A harmonic interior cannot follow a near-conformal boundary
      into a protrusion, which shrinks it exponentially; similarities can (measured on the 41k-tet
      bunny: 90th percentile of σmax/σmin 539 → 9.3, 99th 14673 → 49; flips 75 → 167).
    """
    import scipy.sparse.linalg as spla

    from singval.rotations import polar

    bv = np.flatnonzero(cb.mask)
    H, n = fmap.dirichlet_hessian, fmap.n
    if mode == "harmonic":
        return harmonic_like_solve(H, bv, cb.positions[bv], n, 3)
    if mode not in ("ball", "asap"):
        raise SingvalError(f"unknown initial map {mode!r}; use 'asap', 'ball' or 'harmonic'.")
    B = harmonic_like_solve(H, bv, cb.sphere[bv], n, 3)
    r = np.linalg.norm(B, axis=1)
    U = r[:, None] * sphere_to_cube(B / np.maximum(r, 1e-300)[:, None])
    U = U + harmonic_like_solve(H, bv, cb.positions[bv] - U[bv], n, 3)
    if mode == "ball" or asap_iters <= 0:
        return U
    # the Dirichlet Hessian is L ⊗ I3 (x = U.ravel()): factorise the scalar L on the interior once
    idx = np.arange(n) * 3
    L = H[idx][:, idx].tocsr()
    free = np.setdiff1d(np.arange(n), bv)
    lu = spla.splu(L[free][:, free].tocsc())
    Lfb = L[free][:, bv]
    w9 = fmap.volume_weights
    for _ in range(asap_iters):
        R, S = polar(fmap.differentials(U))
        target = (np.trace(S, axis1=1, axis2=2) / 3.0)[:, None, None] * R
        b = (fmap.D.T @ (w9 * target.ravel())).reshape(n, 3)
        U[free] = lu.solve(b[free] - Lfb @ U[bv])
    return U


#: fTetWild meshes tried before giving up (fTetWild is not deterministic; each later attempt also shrinks
#: the envelope or the edge length): (attempt key, epsilon factor, edge-length factor)
TET_ATTEMPTS: tuple[tuple[int, float, float], ...] = ((0, 1.0, 1.0), (1, 1.0, 1.0), (2, 0.5, 1.0), (3, 0.5, 0.85))


def _tets_and_layout(src, edge_length_fac: float, tetwild_options: dict | None, balance_steps: int, *,
                     cache: bool, cache_dir: str | None, snap: float = LAYOUT_SNAP) -> tuple[tuple, dict[str, float]]:
    """Tet mesh, normalisation, sphere and cube layout; another fTetWild mesh when one is rejected.

    A mesh is rejected when its boundary is not genus 0 (fTetWild closed a near-contact into a tunnel) or
    its cube layout has inverted triangles; the attempts of :data:`TET_ATTEMPTS` follow, and the first
    error is raised (with what was tried) when all fail. After the first rejection, a surface that
    intersects itself is repaired (:func:`~.surface_repair.repair_self_intersections`) and the later
    attempts mesh the repaired surface (the last item of the tuple says what was repaired, else None).
    """
    from singval.apps.parameterization.surface_repair import repair_self_intersections
    from singval.mesh import boundary_faces

    errors: list[str] = []
    first: MeshError | None = None
    times: dict[str, float] = {}
    repaired: dict | None = None  # None: not tried yet; {}: nothing to repair
    repair_line: list[str] = []
    for key, eps_fac, el_fac in TET_ATTEMPTS:
        if errors and repaired is None:
            t0 = time.perf_counter()
            fixed = repair_self_intersections(src)
            times["surface_repair"] = time.perf_counter() - t0
            repaired = {} if fixed is None else fixed[1]
            if fixed is not None:
                src = fixed[0]
                repair_line = ["the input surface intersects itself "
                               f"({repaired['self_intersecting_faces']} triangles); later attempts mesh it repaired"]
        opts = dict(tetwild_options or {})
        if eps_fac != 1.0:
            opts["epsilon"] = float(opts.get("epsilon", 1e-3)) * eps_fac
        t0 = time.perf_counter()
        try:
            V, T = tet_mesh(src, edge_length_fac * el_fac, cache=cache, cache_dir=cache_dir, tetwild_options=opts,
                            attempt=key)
            times["tetrahedralize"] = times.get("tetrahedralize", 0.0) + time.perf_counter() - t0
            n_tets0, n_verts0 = len(T), len(V)
            V, norm = normalise(V, T)
            t1 = time.perf_counter()
            F = boundary_faces(T)
            Sb, sph = spherical_embedding(V, F, balance_steps=balance_steps)
            S = np.zeros_like(V)
            S[:] = Sb
            S, P = _align(S, V, F)
            V = V @ P.T  # rest shape in the principal frame: the cube is axis-aligned in it
            times["sphere"] = time.perf_counter() - t1
            t2 = time.perf_counter()
            V, T, cb = build_cube_boundary(V, T, S, snap=snap)
            times["cube_layout"] = time.perf_counter() - t2
        except MeshError as exc:
            times["tetrahedralize"] = times.get("tetrahedralize", 0.0) + time.perf_counter() - t0
            first = first or exc
            errors.append(f"attempt {key} (epsilon x{eps_fac:g}, edge length x{el_fac:g}): {exc}")
            log.warning("%s: tet mesh rejected (%s); trying another", src.name, exc)
            continue
        return (V, T, S, cb, sph, n_tets0, n_verts0, len(errors) + 1, norm, repaired or None), times
    assert first is not None
    raise MeshError(f"{first} (every one of {len(errors)} fTetWild meshes was rejected: "
                    + "; ".join(repair_line + errors[1:]) + ")") from first


def prepare(source: str | Any, *, edge_length_fac: float = PARAM.edge_length_fac,
            max_faces: int | None = PARAM.max_faces, tetwild_options: dict | None = None,
            balance_steps: int = PARAM.balance_steps, init: str = PARAM.init, cache: bool = PARAM.cache,
            cache_dir: str | None = None, name: str | None = None) -> Prepared:
    """Steps 1–3: load, check, tetrahedralise, normalise, lay the boundary on the cube, harmonic map.

    Parameters
    ----------
    source : str, PathLike or tuple (V (n, 3), F (b, 3))
        A named sample (:data:`~singval.apps.parameterization.sources.SAMPLES`), a surface file, or arrays.
    edge_length_fac : float
        fTetWild target edge length relative to the bounding-box diagonal.
    max_faces : int, optional
        Decimate the surface to at most this many triangles first (:func:`~.sources.decimate`).
    tetwild_options : dict, optional
        More fTetWild options (``epsilon``: envelope size, ``coarsen``...).
    balance_steps : int
        Area-balancing steps of the sphere image (:func:`~.sphere.spherical_embedding`; 0: near-conformal).
    init : {"asap", "ball", "harmonic"}
        Interior of the starting map (:func:`initial_map`).
    cache, cache_dir
        Tetrahedralisation cache (content-hashed).
    name : str, optional

    Returns
    -------
    Prepared

    Raises
    ------
    MeshError
        Not closed / not connected / genus > 0 (naming the counts), tetrahedralisation failure,
        or a boundary too coarse for a cube layout.
    """
    times: dict[str, float] = {}
    src: SurfaceSource = load_source(source, name=name)
    src.info = check_genus0(src.V, src.F, f"{src.name} ({src.origin})")
    src = decimate(src, max_faces) if max_faces else src
    (V, T, S, cb, sph, n_tets0, n_verts0, attempts, norm, repaired), lt = _tets_and_layout(
        src, edge_length_fac, tetwild_options, balance_steps, cache=cache, cache_dir=cache_dir)
    times.update(lt)
    t3 = time.perf_counter()
    fmap = SimplicialMap(V, T)
    bv = np.flatnonzero(cb.mask)
    U_h = initial_map(fmap, cb, mode=init)
    A = fmap.differentials(U_h)
    s = np.linalg.svd(A, compute_uv=False)
    det = np.linalg.det(A)
    times["harmonic"] = time.perf_counter() - t3
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.where(det > 0, s[:, 0] / s[:, -1], np.inf)
    info = {
        "source": src.origin, "surface": src.info, "edge_length_fac": edge_length_fac,
        "tetwild_options": dict(tetwild_options or {}), "max_faces": max_faces,
        "normalisation": "centred at the volume centroid, scaled to unit volume, rotated to principal axes; "
                         "cube [-1/2, 1/2]^3 (volume 1)",
        "scale": norm["scale"], "n_vertices_tetwild": n_verts0, "n_tets_tetwild": n_tets0,
        "n_vertices": len(V), "n_tets": len(T), "n_boundary_vertices": int(bv.size),
        "sphere": sph, "boundary_layout": cb.stats, "tet_attempts": attempts, "surface_repair": repaired,
        "harmonic": {"flips": int(np.sum(det <= 0)), "energy": float(np.sum(fmap.volumes * np.sum(A * A, axis=(1, 2)))),
                     "median_distortion": float(np.median(np.minimum(dist, 1e12))),
                     "p99_distortion": float(np.percentile(np.minimum(dist, 1e12), 99))},
        "prepare_times": times,
    }
    log.info("%s: %d tets (%d after refinement), harmonic map: %d flips, median distortion %.3g",
             src.name, n_tets0, len(T), info["harmonic"]["flips"], info["harmonic"]["median_distortion"])
    return Prepared(src.name, V, T, cb, U_h, info)
