"""Glue from config models to the apps' inputs: the rest mesh and the handles.

Every failure here is bad input and becomes a :class:`singval.errors.ConfigError` that names the
config file, the line and the key (``mesh``, ``handles.1``, ...); nothing has been written yet.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from singval.apps.common import stack_handles
from singval.apps.handles import Handle, rigid_targets, rotation_matrix, select_vertices
from singval.config.models import HandleSpec, MeshAppConfig, MeshSpec, TransformSpec
from singval.errors import ConfigError, SingvalError

__all__ = ["MeshInputs", "build_handles", "build_mesh", "prepare_mesh_app", "select_corners"]

log = logging.getLogger(__name__)


@dataclass
class MeshInputs:
    """Prepared inputs of a mesh application.

    Attributes
    ----------
    V : ndarray, shape (n, d)
        Rest positions (validated, positively oriented elements).
    T : ndarray, shape (m, d+1)
    handles : list of Handle
    """

    V: NDArray[np.float64]
    T: NDArray[np.int64]
    handles: list[Handle]

    @property
    def dim(self) -> int:
        """Spatial dimension d."""
        return int(self.V.shape[1])


def _where(source: str, lines: dict, path: tuple) -> str:
    probe = tuple(path)
    while probe and probe not in lines:
        probe = probe[:-1]
    return f"{source}:{lines[probe]}" if probe in lines else source


def build_mesh(spec: MeshSpec) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The validated rest mesh of a ``mesh:`` section.

    Generated grids: ``counts`` vertices per axis over ``extent`` (default: unit spacing from 1,
    the paper's convention). Files: :func:`singval.mesh.load`. Both pass :func:`singval.mesh.validate`
    (with ``orient``).

    Returns
    -------
    V : ndarray, shape (n, d) ; T : ndarray, shape (m, d+1)

    Raises
    ------
    MeshError
    """
    from singval import mesh as smesh

    if spec.file is not None:
        m = smesh.load(spec.file)
        where = spec.file
    else:
        assert spec.counts is not None  # the mesh model fills them in for 'generate'
        counts = [int(c) for c in spec.counts]
        d = len(counts)
        if spec.extent is None:
            origin, spacing = np.ones(d), np.ones(d)
        else:
            lo, hi = np.asarray(spec.extent[0], float), np.asarray(spec.extent[1], float)
            origin, spacing = lo, (hi - lo) / (np.asarray(counts) - 1)
        if d == 3:
            m = smesh.bar(counts[0], counts[1], counts[2], spacing=spacing.tolist(), origin=origin.tolist())
        else:
            m = smesh.rectangle(counts[0], counts[1], spacing=spacing.tolist(), origin=origin.tolist())
        where = f"{spec.generate} {counts}"
    V, T = smesh.validate(m.vertices, m.elements, orient=spec.orient, where=where)
    return V, T


def select_corners(V: NDArray[np.float64], name: str = "corners") -> NDArray[np.int64]:
    """The vertices nearest to the ``2^d`` corners of the bounding box (sorted, unique).

    Parameters
    ----------
    V : ndarray, shape (n, d)

    Returns
    -------
    ndarray, shape (k,), int64, ``k <= 2^d``
    """
    V = np.asarray(V, dtype=float)
    d = V.shape[1]
    lo, hi = V.min(axis=0), V.max(axis=0)
    bits = (np.arange(2 ** d)[:, None] >> np.arange(d)[None, :]) & 1
    corners = np.where(bits == 1, hi, lo)
    dist = np.linalg.norm(V[None, :, :] - corners[:, None, :], axis=2)
    idx = np.unique(np.argmin(dist, axis=1))
    if idx.size < 2 ** d:
        log.warning("%s: %d of the %d bounding-box corners share their nearest vertex", name, 2 ** d - idx.size, 2 ** d)
    return idx.astype(np.int64)


def _targets(P: NDArray[np.float64], t: TransformSpec | None, d: int) -> NDArray[np.float64]:
    if t is None:
        return P.copy()
    if t.matrix is not None:
        R = rotation_matrix(d, t.matrix)
    elif t.rotate is not None:
        R = rotation_matrix(d, [(axis, deg) for axis, deg in t.rotate])
    else:
        R = None
    out = rigid_targets(P, rotation=R, center=t.center, translation=t.translate)
    if t.jitter is not None and t.jitter.sigma > 0:
        rng = np.random.default_rng(t.jitter.seed)
        out = out + t.jitter.sigma * rng.standard_normal(out.shape)
    return out


def build_handles(specs: Sequence[HandleSpec], V: NDArray[np.float64], *, source: str = "<config>",
                  lines: dict | None = None) -> list[Handle]:
    """Handles (selected vertices and their targets) of a ``handles:`` section.

    Parameters
    ----------
    specs : sequence of HandleSpec
    V : ndarray, shape (n, d)
        Rest positions.
    source : str
        Config file, for error messages.
    lines : dict, optional
        Key path -> line (``singval.config.loader.key_lines``), for error messages.

    Returns
    -------
    list of Handle
        Targets are ``R (p - c) + c + t`` (+ seeded jitter) of the selected rest positions.

    Raises
    ------
    ConfigError
        Empty selection, out-of-range index, coordinate lists of the wrong length, or handles that give
        one vertex two targets.
    """
    lines = lines or {}
    V = np.asarray(V, dtype=float)
    n, d = V.shape
    out: list[Handle] = []
    for i, h in enumerate(specs):
        name = h.name or f"handle{i}"
        key = f"handles.{i}"
        where = _where(source, lines, ("handles", i))
        for sub, length in h.dims_used().items():
            if length != d:
                raise ConfigError(f"{_where(source, lines, ('handles', i, *sub.split('.')))}: {key}.{sub}: has "
                                  f"{length} entries but the mesh is {d}D")
        try:
            if h.corners:
                idx = select_corners(V, name)
            elif h.vertices is not None:
                idx = select_vertices(V, indices=h.vertices, name=name)
            else:
                assert h.box is not None  # the handle model requires one of corners, vertices, box
                box = (h.box.min if h.box.min is not None else [None] * d,
                       h.box.max if h.box.max is not None else [None] * d)
                idx = select_vertices(V, box=box, name=name)
            tgt = _targets(V[idx], h.transform, d)
        except SingvalError as exc:
            text = str(exc)
            text = text[len(name) + 1:].lstrip() if text.startswith(f"{name}:") else text
            raise ConfigError(f"{where}: {key} ({name}): {text}") from None
        out.append(Handle(vertices=idx, targets=tgt, name=name))
        log.info("handle %s: %d vertices", name, idx.size)
    try:
        stack_handles(out, n, d)
    except SingvalError as exc:
        raise ConfigError(f"{_where(source, lines, ('handles',))}: handles: {exc}") from None
    return out


def prepare_mesh_app(cfg: MeshAppConfig, *, source: str = "<config>", lines: dict | None = None) -> MeshInputs:
    """Rest mesh and handles of a mesh application's config (bad input → ConfigError naming the key)."""
    lines = lines or {}
    try:
        V, T = build_mesh(cfg.mesh)
    except SingvalError as exc:
        key = "mesh.file" if cfg.mesh.file is not None else "mesh"
        raise ConfigError(f"{_where(source, lines, tuple(key.split('.')))}: {key}: {exc}") from None
    handles = build_handles(cfg.handles, V, source=source, lines=lines)
    return MeshInputs(V=V, T=T, handles=handles)
