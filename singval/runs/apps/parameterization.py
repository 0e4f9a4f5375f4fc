"""Runner of the volumetric parameterisation: the surface is read and checked (closed, connected, genus 0)
in :func:`prepare_parameterization`; results are written by :mod:`singval.runs.param_outputs`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from singval.config.models import PARAM_SAMPLES, ParameterizationConfig
from singval.errors import ConfigError, SingvalError
from singval.options import ParamLoopOptions, ParamOptions, call_kwargs
from singval.runs.apps.registry import Progress, at, check_backend, register, solver_kwargs, writer

__all__ = ["ParamInputs", "prepare_parameterization", "run_parameterization"]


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
    from singval.apps.parameterization import check_genus0, load_source

    label = cfg.surface if cfg.surface in PARAM_SAMPLES else Path(cfg.surface).stem
    try:
        src = load_source(cfg.surface, name=label)
        info = check_genus0(src.V, src.F, label)
    except SingvalError as exc:
        raise ConfigError(f"{at(source, lines, 'surface')}: surface: {exc}") from None
    return ParamInputs(source=cfg.surface, name=src.name, surface={"origin": src.origin, **info})


def _check_parameterization(cfg: ParameterizationConfig, source: str, lines: dict) -> None:
    if cfg.loop.phase1_solver is not None:  # null: the app's choice (after SINGVAL_ADMM its own, else CLARABEL)
        check_backend(cfg.loop.phase1_solver, at(source, lines, "loop", "phase1_solver"), "loop.phase1_solver")


@register("parameterization", prepare=prepare_parameterization, write=writer("param_outputs", "write_param_outputs"),
          check=_check_parameterization)
def run_parameterization(cfg: ParameterizationConfig, inputs: ParamInputs, progress: Progress) -> Any:
    """:func:`singval.apps.parameterization.parameterize` with the config's mesh, bound and loop settings."""
    from singval.apps.parameterization import parameterize

    return parameterize(inputs.source, tetwild_options=cfg.tetwild.options() or None, name=inputs.name,
                        progress=progress, **call_kwargs(cfg, ParamOptions), **call_kwargs(cfg.loop, ParamLoopOptions),
                        **solver_kwargs(cfg))
