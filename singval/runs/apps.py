"""One runner per application: config model → the app's plain-argument call.

Adding an application: a pydantic model in :mod:`singval.config.models` and a function here
decorated with ``@register("<app>", prepare=..., write=...)``. Mesh applications reuse
:func:`singval.runs.setup.prepare_mesh_app` (rest mesh + handles, checked before anything is
written) and :func:`singval.runs.outputs.write_map_outputs` (result files of a ``MapResult``).
The rotation applications use :func:`prepare_rotation_app` (the config's rotation specs as matrices)
and the writers of :mod:`singval.runs.rotation_outputs`.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from singval.config.models import (
    DeformationConfig,
    KarcherMeanConfig,
    QuasiconformalConfig,
    RotationAppConfig,
    RotationExploreConfig,
    RotationGeodesicConfig,
    RotationSpec,
    RunConfigBase,
)
from singval.errors import ConfigError
from singval.runs.setup import MeshInputs, prepare_mesh_app

__all__ = ["RUNNERS", "AppRunner", "RotationInputs", "get_runner", "prepare_rotation_app", "register",
           "rotation_from_spec"]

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
    kw: dict[str, Any] = {"solver": cfg.solver.name, "tolerance": cfg.solver.tolerance, "rtol": cfg.certify.rtol}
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
    kw: dict[str, Any] = {"max_iters": cfg.loop.max_iters, "tolerance": cfg.solver.tolerance}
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
