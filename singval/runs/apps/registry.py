"""The runner registry: ``@register("<app>", prepare=..., write=..., check=...)`` and :func:`get_runner`, plus
the helpers the per-app runners share (``file:line`` of a key, lazy writers, solver keywords).

A runner passes a config's values to its app with :func:`singval.options.call_kwargs`: the option fields
have the app's keyword names, so nothing is copied key by key here.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from singval.config.models import RunConfigBase
from singval.errors import ConfigError
from singval.options import CertifyOptions, SolverOptions, call_kwargs
from singval.runs.setup import prepare_mesh_app

__all__ = ["RUNNERS", "AppRunner", "Progress", "at", "check_backend", "get_runner", "register", "solver_kwargs",
           "writer"]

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
    write : callable ``(result, cfg, inputs, folder) -> dict``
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


def _no_check(cfg: RunConfigBase, source: str, lines: dict) -> None:
    """Nothing beyond the model."""


def register(app: str, *, prepare: Callable[..., Any] = prepare_mesh_app, write: Callable[..., dict] | None = None,
             check: Callable[..., None] | None = None) -> Callable:
    """Decorator registering ``run(cfg, inputs, progress)`` as the runner of ``app``.

    ``write`` defaults to :func:`singval.runs.outputs.write_map_outputs`, ``check`` to none.
    """

    def deco(fn: Callable[[Any, Any, Progress], Any]) -> Callable:
        RUNNERS[app] = AppRunner(app=app, prepare=prepare, run=fn, check=check or _no_check,
                                 write=write or writer("outputs", "write_map_outputs"))
        return fn

    return deco


def get_runner(app: str) -> AppRunner:
    """The runner registered for ``app`` (ConfigError if none)."""
    if app not in RUNNERS:
        raise ConfigError(f"no runner for app {app!r}; registered: {', '.join(sorted(RUNNERS))}")
    return RUNNERS[app]


def accepts(fn: Callable, arg: str) -> bool:
    """Whether ``fn`` has a parameter ``arg``."""
    return arg in inspect.signature(fn).parameters


def solver_kwargs(cfg: RunConfigBase, fn: Callable | None = None) -> dict[str, Any]:
    """``solver``, ``tolerance``, ``rtol`` and (when set, and ``fn`` takes them) ``solver_options`` of ``cfg``."""
    kw = {**call_kwargs(cfg.solver, SolverOptions, skip=("options",)), **call_kwargs(cfg.certify, CertifyOptions)}
    if cfg.solver.options and (fn is None or accepts(fn, "solver_options")):
        kw["solver_options"] = dict(cfg.solver.options)
    return kw


def at(source: str, lines: dict | None, *path: str | int) -> str:
    """``file:line`` of the deepest known key along ``path`` (``file`` alone when none is known)."""
    lines, probe = lines or {}, tuple(path)
    while probe and probe not in lines:
        probe = probe[:-1]
    return f"{source}:{lines[probe]}" if probe in lines else source


def writer(module: str, name: str) -> Callable[..., dict]:
    """``singval.runs.<module>.<name>``, imported when first called (the writers import plotting)."""

    def write(result: Any, cfg: Any, inputs: Any, folder: Any) -> dict:
        return getattr(importlib.import_module(f"singval.runs.{module}"), name)(result, cfg, inputs, folder)

    write.__name__ = name
    return write


def check_backend(name: str, where: str, key: str) -> None:
    """ConfigError at ``where`` unless ``name`` is a known solver backend."""
    from singval.errors import SolverError
    from singval.solvers.registry import get_backend

    try:
        get_backend(name)
    except SolverError as exc:
        raise ConfigError(f"{where}: {key}: {exc}") from None
