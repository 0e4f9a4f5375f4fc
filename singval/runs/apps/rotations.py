"""Runners of the rotation applications: the config's rotation specs become matrices in
:func:`prepare_rotation_app`; results are written by :mod:`singval.runs.rotation_outputs`."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from singval.config.models import (
    KarcherMeanConfig,
    RotationAppConfig,
    RotationExploreConfig,
    RotationGeodesicConfig,
    RotationSpec,
    RunConfigBase,
)
from singval.errors import ConfigError
from singval.options import ExploreOptions, GeodesicOptions, KarcherOptions, call_kwargs
from singval.runs.apps.registry import Progress, at, register, writer

__all__ = ["RotationInputs", "prepare_rotation_app", "rotation_from_spec", "run_karcher_mean",
           "run_rotation_explore", "run_rotation_geodesic"]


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


def rotation_from_spec(spec: RotationSpec) -> Any:
    """The :class:`scipy.spatial.transform.Rotation` of one validated rotation spec.

    Raises
    ------
    ValueError
        When scipy rejects the spec (the config models check the same rules first).
    """
    from scipy.spatial.transform import Rotation

    form = spec.form
    v: Any = getattr(spec, form)  # the one form that is set
    if form == "axis_angle":
        axis = np.asarray(v[:3], dtype=float)
        return Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(v[3]))
    if form == "rotvec":
        return Rotation.from_rotvec(v, degrees=bool(spec.degrees))
    if form == "quat":
        q = list(v)
        return Rotation.from_quat(q[1:] + q[:1] if spec.scalar_first else q)  # scipy: scalar last
    if form == "matrix":
        return Rotation.from_matrix(v)
    if form == "euler":
        return Rotation.from_euler(v.seq, v.angles if len(v.angles) > 1 else v.angles[0], degrees=v.degrees)
    return Rotation.from_mrp(v)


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

    mats, keys = [], []
    for key, spec in _rotation_specs(cfg):
        path = tuple(int(p) if p.isdigit() else p for p in key.split("."))
        try:
            R = rotation_from_spec(spec).as_matrix()
        except ValueError as exc:
            raise ConfigError(f"{at(source, lines, *path)}: {key}: {exc}") from None
        mats.append(R)
        keys.append(key)
    weights = None
    if isinstance(cfg, KarcherMeanConfig) and cfg.weights is not None:
        weights = np.asarray(cfg.weights, dtype=float)
    return RotationInputs(rotations=project_to_rotations(np.stack(mats)), keys=keys, weights=weights)


def _check_rotation_app(cfg: RunConfigBase, source: str, lines: dict) -> None:
    """Nothing beyond the model: the rotation apps pass ``solver.options`` on to the solver."""


def _rotation_loop_kwargs(cfg: RotationAppConfig, progress: Progress) -> dict:
    """Loop options for :func:`singval.solve` (only those the config sets), the solver and a progress callback."""
    kw: dict[str, Any] = {"solver": cfg.solver.name, "max_iters": cfg.loop.max_iters,
                          "preset": cfg.solver.tolerance, "return_result": True}
    for key in ("tol", "step_tol"):
        if getattr(cfg.loop, key) is not None:
            kw[key] = getattr(cfg.loop, key)
    if cfg.solver.options:
        kw["solver_options"] = dict(cfg.solver.options)
    t0 = time.perf_counter()
    count = [0]

    def callback(rec: Any) -> None:
        row = rec.to_dict()
        row["index"], row["elapsed"] = count[0], time.perf_counter() - t0
        count[0] += 1
        progress(row)

    kw["callback"] = callback
    return kw


@register("rotation_geodesic", prepare=prepare_rotation_app,
          write=writer("rotation_outputs", "write_geodesic_outputs"), check=_check_rotation_app)
def run_rotation_geodesic(cfg: RotationGeodesicConfig, inputs: RotationInputs, progress: Progress) -> Any:
    """:func:`singval.apps.rotations.geodesic` on every path of the config (one batch)."""
    from singval.apps.rotations import geodesic

    return geodesic(inputs.starts, inputs.ends, **call_kwargs(cfg, GeodesicOptions),
                    **_rotation_loop_kwargs(cfg, progress))


@register("karcher_mean", prepare=prepare_rotation_app, write=writer("rotation_outputs", "write_karcher_outputs"),
          check=_check_rotation_app)
def run_karcher_mean(cfg: KarcherMeanConfig, inputs: RotationInputs, progress: Progress) -> Any:
    """:func:`singval.apps.rotations.karcher_mean` of the config's rotations and weights."""
    from singval.apps.rotations import karcher_mean

    return karcher_mean(inputs.rotations, inputs.weights, **call_kwargs(cfg, KarcherOptions),
                        **_rotation_loop_kwargs(cfg, progress))


@register("rotation_explore", prepare=prepare_rotation_app, write=writer("rotation_outputs", "write_explore_outputs"),
          check=_check_rotation_app)
def run_rotation_explore(cfg: RotationExploreConfig, inputs: RotationInputs, progress: Progress) -> Any:
    """:func:`singval.apps.rotations.explore` on the config's corners and grid shape."""
    from singval.apps.rotations import explore

    return explore(inputs.rotations, tuple(cfg.shape), **call_kwargs(cfg, ExploreOptions, skip=("shape",)),
                   **_rotation_loop_kwargs(cfg, progress))
