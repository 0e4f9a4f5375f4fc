"""One runner per application: config model → the app's plain-argument call.

Adding an application: a pydantic model in :mod:`singval.config.models` and a function here
decorated with ``@register("<app>", prepare=..., write=...)``. Mesh applications reuse
:func:`singval.runs.setup.prepare_mesh_app` (rest mesh + handles, checked before anything is
written) and :func:`singval.runs.outputs.write_map_outputs` (result files of a ``MapResult``).
The rotation applications use :func:`prepare_rotation_app` (the config's rotation specs as matrices)
and the writers of :mod:`singval.runs.rotation_outputs`. The surface applications (``parameterization``,
``nonrigid_icp``) read their surfaces in :func:`prepare_parameterization` / :func:`prepare_icp` and write
with :mod:`singval.runs.param_outputs` / :mod:`singval.runs.icp_outputs`.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from singval.config.models import (
    ICP_SOURCES,
    PARAM_SAMPLES,
    DeformationConfig,
    KarcherMeanConfig,
    NonrigidIcpConfig,
    ParameterizationConfig,
    QuasiconformalConfig,
    RotationAppConfig,
    RotationExploreConfig,
    RotationGeodesicConfig,
    RotationSpec,
    RunConfigBase,
)
from singval.errors import ConfigError, SingvalError
from singval.runs.setup import MeshInputs, prepare_mesh_app

__all__ = ["RUNNERS", "AppRunner", "IcpInputs", "ParamInputs", "RotationInputs", "get_runner", "prepare_icp",
           "prepare_parameterization", "prepare_rotation_app", "register", "rotation_from_spec"]

Progress = Callable[[dict], None]


@dataclass(frozen=True)
class AppRunner:
    """How the runner drives one application.

    Attributes
    ----------
    app : str
        The ``app:`` value.
    prepare : callable ``(cfg, source=..., lines=...) -> inputs``
        Builds the app's inputs; raises ConfigError on bad input (before any folder exists).
    run : callable ``(cfg, inputs, progress) -> result``
        Calls the app (may raise InfeasibleError / SolverError).
    write : callable ``(result, cfg, inputs, folder, summary) -> dict``
        Writes the result files into the (staging) folder; returns extra ``result.json`` entries.
    check : callable ``(cfg, source, lines) -> None``, optional
        Extra checks of the config against the app's signature (e.g. unsupported options).
    """

    app: str
    prepare: Callable[..., Any]
    run: Callable[[Any, Any, Progress], Any]
    write: Callable[..., dict]
    check: Callable[..., None] | None = None


RUNNERS: dict[str, AppRunner] = {}


def register(app: str, *, prepare: Callable[..., Any] = prepare_mesh_app, write: Callable[..., dict] | None = None,
             check: Callable[..., None] | None = None) -> Callable:
    """Decorator registering ``run(cfg, inputs, progress)`` as the runner of ``app``."""

    def deco(fn: Callable[[Any, Any, Progress], Any]) -> Callable:
        from singval.runs.outputs import write_map_outputs

        RUNNERS[app] = AppRunner(app=app, prepare=prepare, run=fn, write=write or write_map_outputs,
                                 check=check or _check_solver_options(fn))
        return fn

    return deco


def get_runner(app: str) -> AppRunner:
    """The runner registered for ``app`` (ConfigError if none)."""
    if app not in RUNNERS:
        raise ConfigError(f"no runner for app {app!r}; registered: {', '.join(sorted(RUNNERS))}")
    return RUNNERS[app]


def _app_function(name: str) -> Callable:
    if name == "deformation":
        from singval.apps.deformation import deform

        return deform
    from singval.apps.quasiconformal import extremal_quasiconformal

    return extremal_quasiconformal


def _accepts(fn: Callable, arg: str) -> bool:
    return arg in inspect.signature(fn).parameters


def _check_solver_options(run_fn: Callable) -> Callable[..., None]:
    def check(cfg: RunConfigBase, source: str, lines: dict) -> None:
        if cfg.solver.options and not _accepts(_app_function(cfg.app), "solver_options"):
            line = lines.get(("solver", "options"), lines.get(("solver",), 1))
            raise ConfigError(f"{source}:{line}: solver.options: the {cfg.app} app does not take solver options "
                              "yet; remove them (use solver.tolerance: low | default | high)")

    return check


def _solver_kwargs(fn: Callable, cfg: RunConfigBase) -> dict:
    kw: dict[str, Any] = {"solver": cfg.solver.name, "preset": cfg.solver.tolerance, "rtol": cfg.certify.rtol}
    if cfg.solver.options and _accepts(fn, "solver_options"):
        kw["solver_options"] = dict(cfg.solver.options)
    return kw


@register("deformation")
def run_deformation(cfg: DeformationConfig, inputs: MeshInputs, progress: Progress):
    """:func:`singval.apps.deformation.deform` with the config's energy, constraints and loop settings."""
    fn = _app_function("deformation")
    return fn(inputs.V, inputs.T, inputs.handles, energy=cfg.energy,
              constraint=[(c.type, float(c.k)) for c in cfg.constraints], init=cfg.init,
              max_iters=cfg.loop.max_iters, tol=cfg.loop.tol, phase1=cfg.loop.phase1, progress=progress,
              **_solver_kwargs(fn, cfg))


@register("quasiconformal")
def run_quasiconformal(cfg: QuasiconformalConfig, inputs: MeshInputs, progress: Progress):
    """:func:`singval.apps.quasiconformal.extremal_quasiconformal` with the config's eqc settings."""
    fn = _app_function("quasiconformal")
    return fn(inputs.V, inputs.T, inputs.handles, k0=cfg.k0, k_tol=cfg.k_tol, max_outer=cfg.max_outer,
              max_iters=cfg.loop.max_iters, energy_budget=cfg.energy_budget, early_reset=cfg.early_reset,
              init=cfg.init, tol=cfg.loop.tol, progress=progress, **_solver_kwargs(fn, cfg))


# --------------------------------------------------------------------------------------------- rotations


@dataclass
class RotationInputs:
    """The rotations of a rotation app's config, as matrices.

    Attributes
    ----------
    rotations : ndarray, shape (k, 3, 3)
        In config order. rotation_geodesic: ``from, to`` of each path in turn (``from``/``to`` first,
        then ``pairs``); karcher_mean: ``rotations``; rotation_explore: ``corners`` (TL, TR, BL, BR).
    keys : list of str
        The config key of each rotation (``"from"``, ``"pairs.0.to"``, ``"rotations.2"``, ...).
    weights : ndarray, shape (k,) or None
        karcher_mean's weights as given (the app normalises them).
    """

    rotations: np.ndarray
    keys: list[str] = field(default_factory=list)
    weights: np.ndarray | None = None

    @property
    def starts(self) -> np.ndarray:
        """rotation_geodesic: the ``from`` rotation of each path, shape (B, 3, 3)."""
        return self.rotations[0::2]

    @property
    def ends(self) -> np.ndarray:
        """rotation_geodesic: the ``to`` rotation of each path, shape (B, 3, 3)."""
        return self.rotations[1::2]


def rotation_from_spec(spec: RotationSpec):
    """The :class:`scipy.spatial.transform.Rotation` of one validated rotation spec.

    Raises
    ------
    ValueError
        When scipy rejects the spec (the config models check the same rules first).
    """
    from scipy.spatial.transform import Rotation

    form = spec.form
    if form == "axis_angle":
        axis = np.asarray(spec.axis_angle[:3], dtype=float)
        return Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(spec.axis_angle[3]))
    if form == "rotvec":
        return Rotation.from_rotvec(spec.rotvec, degrees=bool(spec.degrees))
    if form == "quat":
        q = list(spec.quat)
        return Rotation.from_quat(q[1:] + q[:1] if spec.scalar_first else q)  # scipy: scalar last
    if form == "matrix":
        return Rotation.from_matrix(spec.matrix)
    if form == "euler":
        e = spec.euler
        return Rotation.from_euler(e.seq, e.angles if len(e.angles) > 1 else e.angles[0], degrees=e.degrees)
    return Rotation.from_mrp(spec.mrp)


def _rotation_specs(cfg: RotationAppConfig) -> list[tuple[str, RotationSpec]]:
    if isinstance(cfg, RotationGeodesicConfig):
        out = []
        for key, a, b in cfg.endpoints():
            out += [(f"{key}from", a), (f"{key}to", b)]
        return out
    if isinstance(cfg, KarcherMeanConfig):
        return [(f"rotations.{i}", r) for i, r in enumerate(cfg.rotations)]
    if isinstance(cfg, RotationExploreConfig):
        return [(f"corners.{i}", r) for i, r in enumerate(cfg.corners)]
    raise ConfigError(f"{cfg.app}: not a rotation application")


def prepare_rotation_app(cfg: RotationAppConfig, *, source: str = "<config>", lines: dict | None = None
                         ) -> RotationInputs:
    """The config's rotations as exact rotation matrices (bad input -> ConfigError naming key and line)."""
    from singval.rotations import project_to_rotations

    lines = lines or {}
    mats, keys = [], []
    for key, spec in _rotation_specs(cfg):
        path = tuple(int(p) if p.isdigit() else p for p in key.split("."))
        try:
            R = rotation_from_spec(spec).as_matrix()
        except ValueError as exc:
            probe = path
            while probe and probe not in lines:
                probe = probe[:-1]
            where = f"{source}:{lines[probe]}" if probe in lines else source
            raise ConfigError(f"{where}: {key}: {exc}") from None
        mats.append(R)
        keys.append(key)
    weights = None
    if isinstance(cfg, KarcherMeanConfig) and cfg.weights is not None:
        weights = np.asarray(cfg.weights, dtype=float)
    return RotationInputs(rotations=project_to_rotations(np.stack(mats)), keys=keys, weights=weights)


def _check_rotation_app(cfg: RunConfigBase, source: str, lines: dict) -> None:
    """Nothing beyond the model: the rotation apps pass ``solver.options`` on to the solver."""


def _rotation_loop_kwargs(cfg: RotationAppConfig, progress: Progress) -> dict:
    """Loop options for :func:`singval.solve` (only those the config sets) and a progress callback."""
    kw: dict[str, Any] = {"max_iters": cfg.loop.max_iters, "preset": cfg.solver.tolerance}
    for key in ("tol", "step_tol"):
        if getattr(cfg.loop, key) is not None:
            kw[key] = getattr(cfg.loop, key)
    if cfg.solver.options:
        kw["solver_options"] = dict(cfg.solver.options)
    t0 = time.perf_counter()
    count = [0]

    def callback(rec) -> None:
        row = rec.to_dict()
        row["index"], row["elapsed"] = count[0], time.perf_counter() - t0
        count[0] += 1
        progress(row)

    kw["callback"] = callback
    return kw


def _rotation_writer(name: str) -> Callable[..., dict]:
    def write(result, cfg, inputs, folder) -> dict:
        from singval.runs import rotation_outputs

        return getattr(rotation_outputs, name)(result, cfg, inputs, folder)

    write.__name__ = name
    return write


@register("rotation_geodesic", prepare=prepare_rotation_app, write=_rotation_writer("write_geodesic_outputs"),
          check=_check_rotation_app)
def run_rotation_geodesic(cfg: RotationGeodesicConfig, inputs: RotationInputs, progress: Progress):
    """:func:`singval.apps.rotations.geodesic` on every path of the config (one batch)."""
    from singval.apps.rotations import geodesic

    return geodesic(inputs.starts, inputs.ends, cfg.n_segments, solver=cfg.solver.name, batch=cfg.batch,
                    return_result=True, **_rotation_loop_kwargs(cfg, progress))


@register("karcher_mean", prepare=prepare_rotation_app, write=_rotation_writer("write_karcher_outputs"),
          check=_check_rotation_app)
def run_karcher_mean(cfg: KarcherMeanConfig, inputs: RotationInputs, progress: Progress):
    """:func:`singval.apps.rotations.karcher_mean` of the config's rotations and weights."""
    from singval.apps.rotations import karcher_mean

    return karcher_mean(inputs.rotations, inputs.weights, n_links=cfg.n_links, solver=cfg.solver.name,
                        return_result=True, **_rotation_loop_kwargs(cfg, progress))


@register("rotation_explore", prepare=prepare_rotation_app, write=_rotation_writer("write_explore_outputs"),
          check=_check_rotation_app)
def run_rotation_explore(cfg: RotationExploreConfig, inputs: RotationInputs, progress: Progress):
    """:func:`singval.apps.rotations.explore` on the config's corners and grid shape."""
    from singval.apps.rotations import explore

    return explore(inputs.rotations, tuple(cfg.shape), n_links=cfg.n_links, solver=cfg.solver.name,
                   warm_start=cfg.warm_start, return_result=True, **_rotation_loop_kwargs(cfg, progress))


# ------------------------------------------------------------------------------------ surface applications


def _at(source: str, lines: dict | None, *path: str | int) -> str:
    """``file:line`` of the deepest known key along ``path`` (``file`` alone when none is known)."""
    lines, probe = lines or {}, tuple(path)
    while probe and probe not in lines:
        probe = probe[:-1]
    return f"{source}:{lines[probe]}" if probe in lines else source


def _writer(module: str, name: str) -> Callable[..., dict]:
    def write(result, cfg, inputs, folder) -> dict:
        import importlib

        return getattr(importlib.import_module(f"singval.runs.{module}"), name)(result, cfg, inputs, folder)

    write.__name__ = name
    return write


def _check_backend(name: str, where: str, key: str) -> None:
    from singval.errors import SolverError
    from singval.solvers.registry import get_backend

    try:
        get_backend(name)
    except SolverError as exc:
        raise ConfigError(f"{where}: {key}: {exc}") from None


@dataclass
class ParamInputs:
    """The checked input surface of a parameterisation.

    Attributes
    ----------
    source : str
        A sample name or the surface file (what :func:`~singval.apps.parameterization.parameterize` reads).
    name : str
        Label of the model (sample name or file stem).
    surface : dict
        Topology of the input surface (vertices, faces, boundary edges, components, genus).
    """

    source: str
    name: str
    surface: dict = field(default_factory=dict)


def prepare_parameterization(cfg: ParameterizationConfig, *, source: str = "<config>", lines: dict | None = None
                             ) -> ParamInputs:
    """Read the surface and check it is closed, connected and genus 0 (bad input -> ConfigError at ``surface``)."""
    from pathlib import Path

    from singval.apps.parameterization import check_genus0, load_source

    label = cfg.surface if cfg.surface in PARAM_SAMPLES else Path(cfg.surface).stem
    try:
        src = load_source(cfg.surface, name=label)
        info = check_genus0(src.V, src.F, label)
    except SingvalError as exc:
        raise ConfigError(f"{_at(source, lines, 'surface')}: surface: {exc}") from None
    return ParamInputs(source=cfg.surface, name=src.name, surface={"origin": src.origin, **info})


def _check_parameterization(cfg: ParameterizationConfig, source: str, lines: dict) -> None:
    _check_backend(cfg.loop.phase1_solver, _at(source, lines, "loop", "phase1_solver"), "loop.phase1_solver")


@register("parameterization", prepare=prepare_parameterization, write=_writer("param_outputs", "write_param_outputs"),
          check=_check_parameterization)
def run_parameterization(cfg: ParameterizationConfig, inputs: ParamInputs, progress: Progress):
    """:func:`singval.apps.parameterization.parameterize` with the config's mesh, bound and loop settings."""
    from singval.apps.parameterization import parameterize

    lp = cfg.loop
    return parameterize(inputs.source, edge_length_fac=cfg.edge_length_fac, max_faces=cfg.max_faces,
                        tetwild_options=cfg.tetwild.options() or None, k=float(cfg.k), solver=cfg.solver.name,
                        max_iters=lp.max_iters, init_max_iters=lp.init_max_iters, phase1_max_iters=lp.phase1_max_iters,
                        phase1_solver=lp.phase1_solver, tol=lp.tol, preset=cfg.solver.tolerance,
                        solver_options=dict(cfg.solver.options) or None, balance_steps=cfg.balance_steps,
                        init=cfg.init, rtol=cfg.certify.rtol, cache=cfg.cache, name=inputs.name, progress=progress)


@dataclass
class IcpInputs:
    """The surfaces of a non-rigid ICP run.

    Attributes
    ----------
    source, target : (ndarray (n, 3), ndarray (k, 3))
    pair : RegistrationPair or None
        The synthetic pair (with ground truth ``truth``, ``observed``, ``deformation``) when the config
        gives ``deformation``; None for a target file.
    source_label, target_label : str
    """

    source: tuple[np.ndarray, np.ndarray]
    target: tuple[np.ndarray, np.ndarray]
    pair: Any = None
    source_label: str = "source"
    target_label: str = "target"


def prepare_icp(cfg: NonrigidIcpConfig, *, source: str = "<config>", lines: dict | None = None) -> IcpInputs:
    """The source and target surfaces: a synthetic pair with ground truth (``deformation``) or two surfaces
    (``target``). Bad input -> ConfigError naming ``source``, ``target`` or ``deformation``."""
    from pathlib import Path

    from singval.apps.nonrigid_icp import make_pair
    from singval.apps.nonrigid_icp.pairs import load_source
    from singval.mesh import load_surface

    def label(ref: str) -> str:
        return ref if ref in ICP_SOURCES else Path(ref).stem

    def read(ref: str, key: str):
        try:
            return load_source(ref, cfg.source_faces) if ref in ICP_SOURCES else load_surface(ref)
        except (SingvalError, ValueError) as exc:
            raise ConfigError(f"{_at(source, lines, key)}: {key}: {exc}") from None

    src_label = label(cfg.source)
    if cfg.deformation is None:
        S, T = read(cfg.source, "source"), read(cfg.target, "target")
        return IcpInputs(source=S, target=T, source_label=src_label, target_label=label(cfg.target))
    d = cfg.deformation
    S = read(cfg.source, "source")  # a sample is decimated to source_faces here, as make_pair(name) does
    try:
        pair = make_pair(S, d.kind, seed=d.seed, strength=d.strength, noise=d.noise, resample=d.resample,
                         missing=d.missing, rotation_deg=d.rotation_deg, translation=d.translation,
                         name=f"{src_label}-{d.kind}")
    except (SingvalError, ValueError) as exc:
        raise ConfigError(f"{_at(source, lines, 'deformation')}: deformation: {exc}") from None
    return IcpInputs(source=pair.source, target=pair.target, pair=pair, source_label=src_label,
                     target_label=f"{pair.name} (synthetic, seed {d.seed})")


def _check_icp(cfg: NonrigidIcpConfig, source: str, lines: dict) -> None:
    if cfg.method == "amberg":
        from singval.apps.nonrigid_icp.amberg import amberg_available

        ok, detail = amberg_available()
        if not ok:
            raise ConfigError(f"{_at(source, lines, 'method')}: method: amberg needs trimesh and rtree: {detail}; "
                              "or use method: bsi | baseline")


def _icp_progress(progress: Progress) -> Progress:
    """The ICP's per-outer-iteration rows, labelled for the progress lines (``icp`` n, k or λ_r)."""

    def report(row: dict) -> None:
        n = int(row.get("iteration", 0))
        out = {**row, "phase": "icp", "index": n}
        if row.get("k") is not None:
            out["outer"] = n
        progress(out)

    return report


@register("nonrigid_icp", prepare=prepare_icp, write=_writer("icp_outputs", "write_icp_outputs"), check=_check_icp)
def run_nonrigid_icp(cfg: NonrigidIcpConfig, inputs: IcpInputs, progress: Progress):
    """:func:`singval.apps.nonrigid_icp.register_surfaces` with the config's method, schedule and meshes."""
    from singval.apps.nonrigid_icp import register_surfaces

    e = cfg.enclosing
    return register_surfaces(
        inputs.source, inputs.target, method=cfg.method, k_max=float(cfg.k_max), delta=cfg.delta,
        n_iterations=cfg.n_iterations, extra_iterations=cfg.extra_iterations, inner_iterations=cfg.inner_iterations,
        lambda_f=cfg.lambda_f, lambda_s=cfg.lambda_s, lambda_r_max=cfg.lambda_r_max, lambda_r_min=cfg.lambda_r_min,
        delta_r=cfg.delta_r, correspondence=cfg.correspondence.model_dump(), features=cfg.features,
        hks_times=cfg.hks_times, enclosing=e.method, resolution=e.resolution, max_tets=e.max_tets, offset=e.offset,
        edge_length_fac=e.edge_length_fac, rigid=cfg.rigid, rescale=cfg.rescale, max_scale_ratio=cfg.max_scale_ratio,
        solver=cfg.solver.name, solver_options=dict(cfg.solver.options) or None, preset=cfg.solver.tolerance,
        amberg_steps=cfg.amberg_steps, rtol=cfg.certify.rtol, progress=_icp_progress(progress))
