"""``register_surfaces``: the entry point of the non-rigid ICP app (plain arguments, YAML-friendly)."""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from singval.apps.common import bounds_for
from singval.apps.nonrigid_icp.correspondence import CorrespondenceOptions
from singval.apps.nonrigid_icp.enclosing import EnclosingMesh, embed, enclosing_mesh
from singval.apps.nonrigid_icp.features import heat_kernel_signature
from singval.apps.nonrigid_icp.geometry import Surface, bbox_diagonal, check_source, check_target
from singval.apps.nonrigid_icp.loops import Workspace, baseline_loop, bsi_loop
from singval.apps.nonrigid_icp.measures import isometric_distortion
from singval.apps.nonrigid_icp.result import IcpResult
from singval.apps.nonrigid_icp.rigid import Similarity, rigid_align
from singval.apps.result import BOUND_VIOLATED, CERTIFIED, MapResult
from singval.errors import BoundError, MeshError, SingvalError
from singval.mesh import element_differentials, load_surface
from singval.metrics import certify
from singval.names import IcpMethod, values
from singval.options import CERTIFY, ENCLOSING, ICP, SOLVER
from singval.solvers.presets import resolve_preset

__all__ = ["register_surfaces", "IcpResult", "METHODS"]

log = logging.getLogger("singval.icp")

METHODS = values(IcpMethod)
SurfaceInput = tuple[ArrayLike, ArrayLike] | str | os.PathLike


def _read_surface(s: SurfaceInput, which: str) -> tuple[NDArray, NDArray]:
    if isinstance(s, (str, os.PathLike)):
        return load_surface(s)
    try:
        V, F = s
    except (TypeError, ValueError):
        raise MeshError(f"{which}: pass a (V, F) pair of arrays or a mesh file path; got {type(s).__name__}.") \
            from None
    return np.asarray(V), np.asarray(F)


def _rms_radius(V: NDArray) -> float:
    return float(np.sqrt(np.mean(np.sum((V - V.mean(axis=0)) ** 2, axis=1))))


def _features(features, S: Surface, T: Surface, hks_times: int) -> tuple[NDArray | None, NDArray | None]:
    if features is None:
        return None, None
    if isinstance(features, str):
        if features != "hks":
            raise SingvalError(f"features must be None, 'hks' or a (source, target) pair of arrays; got {features!r}.")
        fs, times = heat_kernel_signature(S.V, S.F, n_times=hks_times)
        ft, _ = heat_kernel_signature(T.V, T.F, times=times)
        return fs, ft
    try:
        fs, ft = (np.asarray(f, dtype=float) for f in features)
    except (TypeError, ValueError):
        raise SingvalError("features must be None, 'hks' or a (source, target) pair of arrays.") from None
    fs = fs.reshape(len(fs), -1) if fs.ndim == 1 else fs
    ft = ft.reshape(len(ft), -1) if ft.ndim == 1 else ft
    # one row per input vertex (unused vertices are dropped with the surface) or per used vertex
    if fs.shape[0] != len(S.kept) and fs.shape[0] > S.kept.max():
        fs = fs[S.kept]
    if ft.shape[0] != len(T.kept) and ft.shape[0] > T.kept.max():
        ft = ft[T.kept]
    if fs.shape[0] != len(S.kept) or ft.shape[0] != len(T.kept) or fs.shape[1] != ft.shape[1]:
        raise SingvalError(f"features: need one row per vertex and equal widths; got source {fs.shape} for "
                           f"{len(S.kept)} used vertices, target {ft.shape} for {len(T.kept)}.")
    return fs, ft


def _check_schedule(method: str, k_max: float, delta: float, lambda_r_max: float, lambda_r_min: float,
                    delta_r: float, lambda_f: float, lambda_s: float) -> None:
    """Raise on an unknown method or a bad k / λ schedule (the checks of :func:`register_surfaces`)."""
    if method not in METHODS:
        raise SingvalError(f"Unknown method {method!r}; use one of {', '.join(METHODS)}.")
    if not (isinstance(k_max, (int, float)) and math.isfinite(k_max) and k_max >= 1):
        raise BoundError(f"k_max must be a finite number >= 1 (1 allows only similarities); got {k_max}.")
    if not (math.isfinite(delta) and delta > 0):
        raise BoundError(f"delta (the step of k) must be positive; got {delta}.")
    if k_max == 1:
        raise BoundError("k_max = 1 allows only global similarities, which the rigid alignment already gives; "
                         "use k_max > 1 (e.g. 1.5).")
    if not (lambda_r_max >= lambda_r_min > 0 and delta_r > 1):
        raise BoundError(f"baseline schedule needs lambda_r_max >= lambda_r_min > 0 and delta_r > 1; got "
                         f"{lambda_r_max}, {lambda_r_min}, {delta_r}.")
    if lambda_f <= 0 or lambda_s < 0:
        raise BoundError(f"lambda_f must be > 0 and lambda_s >= 0; got {lambda_f}, {lambda_s}.")


def _initial_alignment(rigid: str | Similarity, S: Surface, T: Surface, rescale: bool) -> Similarity:
    """The similarity taking the source into the target's frame (:func:`~.rigid.rigid_align`)."""
    if isinstance(rigid, Similarity):
        return rigid
    if rigid == "none":
        return Similarity.identity()
    return rigid_align(S.V, S.F, T.V, T.F, init=rigid, scale=rescale)


def _given_mesh(mesh: tuple[ArrayLike, ArrayLike]) -> EnclosingMesh:
    """A caller's tet mesh used as M (validated)."""
    from singval.mesh import validate

    MV, MT = validate(np.asarray(mesh[0], dtype=float), np.asarray(mesh[1]), where="mesh (enclosing)")
    return EnclosingMesh(MV, MT, "given", float("nan"))


def register_surfaces(
    source: SurfaceInput,
    target: SurfaceInput,
    *,
    method: IcpMethod | str = ICP.method,
    k_max: float = ICP.k_max,
    delta: float = ICP.delta,
    n_iterations: int | None = ICP.n_iterations,
    extra_iterations: int = ICP.extra_iterations,
    inner_iterations: int = ICP.inner_iterations,
    lambda_f: float = ICP.lambda_f,
    lambda_s: float = ICP.lambda_s,
    lambda_r_max: float = ICP.lambda_r_max,
    lambda_r_min: float = ICP.lambda_r_min,
    delta_r: float = ICP.delta_r,
    correspondence: CorrespondenceOptions | dict | None = None,
    features: None | str | tuple[ArrayLike, ArrayLike] = ICP.features,
    hks_times: int = ICP.hks_times,
    enclosing: Literal["voxel", "offset"] = ENCLOSING.method,
    resolution: int | None = ENCLOSING.resolution,
    max_tets: int = ENCLOSING.max_tets,
    offset: float = ENCLOSING.offset,
    edge_length_fac: float = ENCLOSING.edge_length_fac,
    mesh: tuple[ArrayLike, ArrayLike] | None = None,
    rigid: Literal["pca", "centroid", "identity", "none"] | Similarity = ICP.rigid,
    rescale: bool = ICP.rescale,
    max_scale_ratio: float = ICP.max_scale_ratio,
    solver: str | None = SOLVER.name,
    solver_options: dict | None = None,
    preset: str = SOLVER.tolerance,
    amberg_steps: Sequence[Sequence[float]] | None = ICP.amberg_steps,
    rtol: float = CERTIFY.rtol,
    progress: Callable[[dict], None] | None = None,
    tolerance: str | None = None,
) -> IcpResult:
    """Register ``source`` to ``target`` by deforming a tet mesh that encloses the source (paper §6.2).

    Parameters
    ----------
    source : (V (n, 3), F (k, 3)) or path
        Closed, edge-manifold triangle surface (open is allowed with ``enclosing="voxel"``).
    target : (V (n', 3), F (k', 3)) or path
        Triangle surface; may be open, noisy, partial.
    method : {"bsi", "baseline", "amberg"}
        bsi-ICP; the baseline (fit + aaap + decreasing arap); or trimesh's
        ``nricp_amberg`` on the surface (needs ``trimesh`` and ``rtree``), whose result is
        then given a volumetric map of the same enclosing mesh by least squares.
    k_max : float, >= 1
        Final isometric-distortion bound of bsi-ICP (also the bound both other methods
        are certified against, so their ``map.status`` says whether they meet it).
    delta : float, > 0
        ``k⁽ⁿ⁾ = 1 + nΔ``.
    n_iterations : int, optional
        Outer ICP iterations; default ``ceil((k_max - 1)/delta) + extra_iterations``.
        The baseline uses the same number.
    extra_iterations : int
        Outer iterations after ``k`` reached ``k_max`` (default count only).
    inner_iterations : int
        Re-anchoring solves (bsi) / local-global steps (baseline) per outer iteration.
    lambda_f, lambda_s : float
        Weights of the fit (eq. 16; pair weights normalised to sum 1, so ``f_fit`` is a mean
        squared distance) and of the aaap smoothness (tet volumes normalised to sum 1). Work
        is done in a frame where the source's bounding-box diagonal is 1, so the defaults
        do not depend on the input's units. ``lambda_s = 1e-3`` was chosen on the benchmark
        pairs (1e-4 under-regularises bsi-ICP's tangential sliding, 1e-2 keeps large twists
        from being fitted; ``benchmarks/icp.py``).
    lambda_r_max, lambda_r_min, delta_r : float
        Baseline rigidity schedule ``λ_r⁽ⁿ⁾ = max(λ_r^max / δ_rⁿ, λ_r^min)``, ``δ_r > 1``.
    correspondence : CorrespondenceOptions or dict, optional
        Pairing: point-to-point / point-to-plane, rejection, backward-term share.
    features : None, "hks" or (source (ns, f), target (nt, f)) arrays
        Weight pairs by descriptor resemblance (heat kernel signature, or given per vertex).
    hks_times : int
        HKS time samples.
    enclosing : {"voxel", "offset"}
        How the auxiliary tet mesh M is built (:func:`~.enclosing.enclosing_mesh`).
    resolution, max_tets, offset, edge_length_fac
        Enclosing-mesh settings (by default a voxel mesh of at most ``max_tets`` tets).
    mesh : (V (n, 3), T (m, 4)), optional
        Use this tet mesh as M instead (it should contain the source).
    rigid : {"pca", "centroid", "identity", "none"} or Similarity
        Initial alignment (:func:`~.rigid.rigid_align`); ``"none"`` keeps the source where it is.
    rescale : bool
        Allow a uniform scale in the initial alignment. Without it, sources and targets whose
        RMS radii differ by more than ``max_scale_ratio`` are refused.
    max_scale_ratio : float
    solver, solver_options, preset
        For bsi's convex solves (:func:`singval.solve`); default SINGVAL_ADMM (4–7× faster
        than CLARABEL on the ~2.7k-tet benchmark meshes, same results). ``tolerance``: the
        deprecated name of ``preset``.
    amberg_steps : sequence of (ws, wl, wn, max_iter), optional
        trimesh's ``steps`` for ``method="amberg"``.
    rtol : float
        Relative tolerance of the certificate.
    progress : callable, optional
        Called with each history row.

    Returns
    -------
    IcpResult

    Raises
    ------
    MeshError
        Empty or degenerate target; non-manifold (or, for ``"offset"``, open) source; bad mesh.
    BoundError
        ``k_max < 1``, ``delta <= 0``, bad λ schedule.
    SingvalError
        Scales too different without ``rescale``; unknown method; trimesh missing for ``"amberg"``.
    """
    t_start = time.perf_counter()
    preset = resolve_preset(preset, tolerance, "register_surfaces")
    _check_schedule(method, k_max, delta, lambda_r_max, lambda_r_min, delta_r, lambda_f, lambda_s)
    if inner_iterations < 1 or (n_iterations is not None and n_iterations < 1) or extra_iterations < 0:
        raise SingvalError("n_iterations and inner_iterations must be >= 1, extra_iterations >= 0.")
    opt = correspondence if isinstance(correspondence, CorrespondenceOptions) else \
        CorrespondenceOptions(**(correspondence or {}))
    opt.check()
    S = check_source(*_read_surface(source, "source"), closed=(enclosing == "offset" and mesh is None))
    T = check_target(*_read_surface(target, "target"))
    if len(T.V) < 4:
        raise MeshError(f"target surface has only {len(T.V)} vertices; registration needs a surface with at least "
                        "4 points.")
    ratio = _rms_radius(T.V) / _rms_radius(S.V)
    if not rescale and not (1.0 / max_scale_ratio <= ratio <= max_scale_ratio):
        raise SingvalError(f"source and target sizes differ by a factor {ratio:.3g} (RMS radius), more than "
                           f"max_scale_ratio = {max_scale_ratio}; rescale one of them, or pass rescale=True to fit a "
                           "uniform scale in the initial alignment.")
    n_iter = n_iterations if n_iterations is not None else int(math.ceil((k_max - 1.0) / delta - 1e-9)) + \
        extra_iterations
    n_iter = max(int(n_iter), 1)

    fs, ft = _features(features, S, T, hks_times)

    X = _initial_alignment(rigid, S, T, rescale)  # source -> target frame
    # normalised frame: the aligned source's centroid at 0, its bounding-box diagonal 1
    SA = X.apply(S.V)
    centre = SA.mean(axis=0)
    L = bbox_diagonal(SA)

    def norm(Y: NDArray) -> NDArray:
        return (Y - centre) / L

    # enclosing mesh, built in the source's own coordinates (so caches and voxels do not depend on the target)
    encl = _given_mesh(mesh) if mesh is not None else enclosing_mesh(
        S.V, S.F, method=enclosing, resolution=resolution, max_tets=max_tets, offset=offset,
        edge_length_fac=edge_length_fac)
    emb = embed(encl.V, encl.T, S.V)
    ws = Workspace(MV=norm(X.apply(encl.V)), MT=encl.T, SV=norm(SA), SF=S.F, TV=norm(T.V), TF=T.F,
                   embedding=emb, corr=opt, source_features=fs, target_features=ft)
    log.info("non-rigid ICP (%s): source %d vertices, target %d, enclosing mesh %d vertices / %d tets, %d outer "
             "iterations", method, len(S.V), len(T.V), len(encl.V), len(encl.T), n_iter)
    params = {"method": method, "k_max": k_max, "delta": delta, "n_iterations": n_iter,
              "inner_iterations": inner_iterations, "lambda_f": lambda_f, "lambda_s": lambda_s,
              "lambda_r_max": lambda_r_max, "lambda_r_min": lambda_r_min, "delta_r": delta_r,
              "correspondence": asdict(opt), "features": features if isinstance(features, str) or features is None
              else "given", "enclosing": encl.method, "resolution": resolution, "max_tets": max_tets,
              "n_tets": int(len(encl.T)), "rescale": rescale,
              "solver": solver, "preset": preset}

    if method == "bsi":
        out = bsi_loop(ws, k_max=k_max, delta=delta, n_iterations=n_iter, inner_iterations=inner_iterations,
                       lambda_f=lambda_f, lambda_s=lambda_s, solver=solver or "SINGVAL_ADMM",
                       solver_options=solver_options, preset=preset, progress=_scaled(progress, L))
    elif method == "baseline":
        out = baseline_loop(ws, lambda_r_max=lambda_r_max, lambda_r_min=lambda_r_min, delta_r=delta_r,
                            n_iterations=n_iter, inner_iterations=inner_iterations, lambda_f=lambda_f,
                            lambda_s=lambda_s, progress=_scaled(progress, L))
    else:
        from singval.apps.nonrigid_icp.amberg import amberg_loop

        out = amberg_loop(ws, steps=amberg_steps, lambda_s=lambda_s, progress=_scaled(progress, L))

    def denorm(Y: NDArray) -> NDArray:
        return np.asarray(Y) * L + centre

    out.history = [_scaled_row(r, L) for r in out.history]
    U = denorm(out.U)
    A = element_differentials(encl.V, encl.T, U)
    cert = certify(A, rtol=rtol, **bounds_for([("bsi", k_max)], A))
    status = CERTIFIED if cert.ok and cert.flips == 0 else BOUND_VIOLATED
    dist = isometric_distortion(encl.V, encl.T, U)
    extra = {"k_final": out.k, "enclosing": encl.method, "enclosing_spacing": encl.spacing,
             "embedding_outside": emb.outside, "rigid": {"R": X.R.tolist(), "t": X.t.tolist(), "scale": X.scale},
             "max_isometric_distortion": dist.max, "mean_isometric_distortion": dist.mean}
    mres = MapResult(app="nonrigid_icp", V=encl.V, T=encl.T, U=U, certificate=cert, status=status,
                     objective=out.objective, solver=out.solver, solver_version=out.solver_version,
                     iterations=out.solves, extra=extra, per_element={"isometric_distortion": dist.per_element},
                     total_time=time.perf_counter() - t_start)
    # a surface-only method: its own surface, not B @ U
    seq = ([denorm(P) for P in out.surfaces] if out.surfaces is not None
           else [emb.apply(denorm(Um)) for Um in out.maps])
    res = IcpResult(method=method, source=(S.V, S.F), target=(T.V, T.F), deformed=seq[-1], map=mres,
                    distortion=dist, history=out.history, sequence=seq, map_sequence=[denorm(Um) for Um in out.maps],
                    rigid=X, embedding=emb, k_max=float(k_max), params=params,
                    total_time=time.perf_counter() - t_start)
    mres.total_time = res.total_time
    return res


_LENGTH_KEYS = ("fit_rms", "fit_rms_source", "induced_fit_rms")


def _scaled_row(row: dict, L: float) -> dict:
    """A copy of a loop row with lengths in target units (the loops work with diagonal 1)."""
    out = dict(row)
    for k in _LENGTH_KEYS:
        if out.get(k) is not None:
            out[k] = float(out[k]) * L
    if out.get("fit_energy") is not None:
        out["fit_energy"] = float(out["fit_energy"]) * L * L
    return out


def _scaled(progress: Callable[[dict], None] | None, L: float) -> Callable[[dict], None] | None:
    if progress is None:
        return None
    return lambda row: progress(_scaled_row(row, L))
