"""Runner of the non-rigid ICP: the source and target surfaces (or a synthetic pair with ground truth) are
made in :func:`prepare_icp`; results are written by :mod:`singval.runs.icp_outputs`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from singval.config.models import ICP_SOURCES, NonrigidIcpConfig
from singval.errors import ConfigError, SingvalError
from singval.options import EnclosingOptions, IcpOptions, PairOptions, call_kwargs
from singval.runs.apps.registry import Progress, at, register, solver_kwargs, writer

__all__ = ["IcpInputs", "prepare_icp", "run_nonrigid_icp"]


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


def _label(ref: str) -> str:
    return ref if ref in ICP_SOURCES else Path(ref).stem


def prepare_icp(cfg: NonrigidIcpConfig, *, source: str = "<config>", lines: dict | None = None) -> IcpInputs:
    """The source and target surfaces: a synthetic pair with ground truth (``deformation``) or two surfaces
    (``target``). Bad input -> ConfigError naming ``source``, ``target`` or ``deformation``."""
    from singval.apps.nonrigid_icp import make_pair
    from singval.apps.nonrigid_icp.pairs import load_source
    from singval.mesh import load_surface

    def read(ref: str, key: str) -> Any:
        try:
            return load_source(ref, cfg.source_faces) if ref in ICP_SOURCES else load_surface(ref)
        except (SingvalError, ValueError) as exc:
            raise ConfigError(f"{at(source, lines, key)}: {key}: {exc}") from None

    src_label = _label(cfg.source)
    if cfg.deformation is None:
        target = str(cfg.target)  # the model requires exactly one of target and deformation
        S, T = read(cfg.source, "source"), read(target, "target")
        return IcpInputs(source=S, target=T, source_label=src_label, target_label=_label(target))
    d = cfg.deformation
    S = read(cfg.source, "source")  # a sample is decimated to source_faces here, as make_pair(name) does
    try:
        pair = make_pair(S, d.kind, name=f"{src_label}-{d.kind}", **call_kwargs(d, PairOptions))
    except (SingvalError, ValueError) as exc:
        raise ConfigError(f"{at(source, lines, 'deformation')}: deformation: {exc}") from None
    return IcpInputs(source=pair.source, target=pair.target, pair=pair, source_label=src_label,
                     target_label=f"{pair.name} (synthetic, seed {d.seed})")


def _check_icp(cfg: NonrigidIcpConfig, source: str, lines: dict) -> None:
    if cfg.method == "amberg":
        from singval.apps.nonrigid_icp.amberg import amberg_available

        ok, detail = amberg_available()
        if not ok:
            raise ConfigError(f"{at(source, lines, 'method')}: method: amberg needs trimesh and rtree: {detail}; "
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


@register("nonrigid_icp", prepare=prepare_icp, write=writer("icp_outputs", "write_icp_outputs"), check=_check_icp)
def run_nonrigid_icp(cfg: NonrigidIcpConfig, inputs: IcpInputs, progress: Progress) -> Any:
    """:func:`singval.apps.nonrigid_icp.register_surfaces` with the config's method, schedule and meshes."""
    from singval.apps.nonrigid_icp import register_surfaces

    return register_surfaces(inputs.source, inputs.target, correspondence=cfg.correspondence.model_dump(),
                             progress=_icp_progress(progress), **call_kwargs(cfg, IcpOptions),
                             **call_kwargs(cfg.enclosing, EnclosingOptions), **solver_kwargs(cfg))
