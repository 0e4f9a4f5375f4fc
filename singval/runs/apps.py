"""One runner per application: config model → the app's plain-argument call.

Adding an application: a pydantic model in :mod:`singval.config.models` and a function here
decorated with ``@register("<app>", prepare=..., write=...)``. Mesh applications reuse
:func:`singval.runs.setup.prepare_mesh_app` (rest mesh + handles, checked before anything is
written) and :func:`singval.runs.outputs.write_map_outputs` (result files of a ``MapResult``).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from singval.config.models import DeformationConfig, QuasiconformalConfig, RunConfigBase
from singval.errors import ConfigError
from singval.runs.setup import MeshInputs, prepare_mesh_app

__all__ = ["RUNNERS", "AppRunner", "get_runner", "register"]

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
