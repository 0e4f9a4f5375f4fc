"""Runners of the mesh applications: deformation and extremal quasiconformal maps.

Their inputs (rest mesh + handles, checked before anything is written) come from
:func:`singval.runs.setup.prepare_mesh_app`; their result files from
:func:`singval.runs.outputs.write_map_outputs` (the registry's defaults).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from singval.config.models import DeformationConfig, QuasiconformalConfig, RunConfigBase
from singval.errors import ConfigError
from singval.options import (
    DeformationLoopOptions,
    DeformationOptions,
    EqcLoopOptions,
    QuasiconformalOptions,
    call_kwargs,
)
from singval.runs.apps.registry import Progress, accepts, register, solver_kwargs
from singval.runs.setup import MeshInputs

__all__ = ["run_deformation", "run_quasiconformal"]


def _app_function(name: str) -> Callable:
    if name == "deformation":
        from singval.apps.deformation import deform

        return deform
    from singval.apps.quasiconformal import extremal_quasiconformal

    return extremal_quasiconformal


def _check_solver_options(cfg: RunConfigBase, source: str, lines: dict) -> None:
    if cfg.solver.options and not accepts(_app_function(cfg.app), "solver_options"):
        line = lines.get(("solver", "options"), lines.get(("solver",), 1))
        raise ConfigError(f"{source}:{line}: solver.options: the {cfg.app} app does not take solver options "
                          "yet; remove them (use solver.tolerance: low | default | high)")


@register("deformation", check=_check_solver_options)
def run_deformation(cfg: DeformationConfig, inputs: MeshInputs, progress: Progress) -> Any:
    """:func:`singval.apps.deformation.deform` with the config's energy, constraints and loop settings."""
    fn = _app_function("deformation")
    return fn(inputs.V, inputs.T, inputs.handles, constraint=[(c.type, float(c.k)) for c in cfg.constraints],
              progress=progress, **call_kwargs(cfg, DeformationOptions),
              **call_kwargs(cfg.loop, DeformationLoopOptions), **solver_kwargs(cfg, fn))


@register("quasiconformal", check=_check_solver_options)
def run_quasiconformal(cfg: QuasiconformalConfig, inputs: MeshInputs, progress: Progress) -> Any:
    """:func:`singval.apps.quasiconformal.extremal_quasiconformal` with the config's eqc settings."""
    fn = _app_function("quasiconformal")
    return fn(inputs.V, inputs.T, inputs.handles, progress=progress, **call_kwargs(cfg, QuasiconformalOptions),
              **call_kwargs(cfg.loop, EqcLoopOptions), **solver_kwargs(cfg, fn))
