"""Tetrahedralisation of closed triangle surfaces with fTetWild (``pytetwild``, MPL-2.0).

fTetWild runs in a subprocess with a temporary working directory: it writes a
``__tracked_surface.stl`` into its working directory, and a crash in the C++
code then cannot take the caller down.

fTetWild returns negatively oriented tets (in our convention); the results here
are re-oriented, checked with :func:`singval.mesh.validate`, and stripped of
unused vertices. :func:`cached_tetrahedralize` stores results on disk, keyed by
a hash of the input surface, the parameters and the pytetwild version.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from singval.atomic import atomic_target
from singval.errors import MeshError
from singval.mesh._arrays import as_elements, as_vertices
from singval.mesh.topology import surface_check
from singval.mesh.validate import remove_unused_vertices, validate

__all__ = ["cached_tetrahedralize", "default_cache_dir", "tetrahedralize"]

log = logging.getLogger(__name__)

_CACHE_VERSION = 1  # bump when the post-processing of tetwild's output changes


def _surface(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    V = as_vertices(V, dims=(3,), name="V (surface vertices)")
    F = as_elements(F, n_cols=3, n_vertices=len(V), name="F (surface triangles)")
    if not np.isfinite(V).all():
        i = int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])
        raise MeshError(f"surface vertex {i} has a non-finite coordinate {V[i].tolist()}.")
    return V, F


def tetrahedralize(V: np.ndarray, F: np.ndarray, *, edge_length_fac: float = 0.05,
                   edge_length_abs: float | None = None, optimize: bool = True,
                   check_surface: bool = True, num_threads: int = 0,
                   **tetwild_options: Any) -> tuple[np.ndarray, np.ndarray]:
    """Fill a closed triangle surface with tets.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
        Surface vertex positions.
    F : ndarray, shape (k, 3)
        Surface triangles.
    edge_length_fac : float, default 0.05
        Target tet edge length relative to the bounding-box diagonal.
    edge_length_abs : float, optional
        Absolute target edge length (overrides ``edge_length_fac``).
    optimize : bool, default True
        Let fTetWild improve element quality.
    check_surface : bool, default True
        Require a closed, edge-manifold input (see
        :func:`singval.mesh.topology.surface_check`).
    num_threads : int, default 0
        fTetWild threads (0: all cores).
    **tetwild_options
        Passed on to ``pytetwild.tetrahedralize`` (e.g. ``epsilon``, ``coarsen``).

    Returns
    -------
    V : ndarray, shape (n', 3), float64
    T : ndarray, shape (m, 4), int64
        Positively oriented tets, no unused vertices.

    Raises
    ------
    MeshError
        The surface is malformed or not closed, or fTetWild returns no tets.
    """
    V, F = _surface(V, F)
    if check_surface:
        surface_check(V, F, closed=True, manifold=True, where="tetrahedralize")
    if not edge_length_fac > 0:
        raise MeshError(f"edge_length_fac must be positive; got {edge_length_fac}.")
    options = dict(edge_length_fac=float(edge_length_fac), edge_length_abs=edge_length_abs,
                   optimize=bool(optimize), num_threads=int(num_threads), quiet=True, **tetwild_options)
    Vt, Tt = _run_tetwild(V, F, options)
    Vt = np.asarray(Vt, dtype=np.float64)
    Tt = np.asarray(Tt, dtype=np.int64)
    if Tt.ndim != 2 or len(Tt) == 0:
        raise MeshError(
            f"tetrahedralize: fTetWild produced no tets from a surface with {len(V)} vertices and "
            f"{len(F)} triangles; the surface probably encloses no volume (open or flat). Close it, "
            "or lower edge_length_fac."
        )
    # fTetWild's tets are negatively oriented in our convention; orient each tet.
    e = Vt[Tt[:, 1:]] - Vt[Tt[:, :1]]
    neg = np.linalg.det(e) < 0
    Tt[neg] = Tt[neg][:, [0, 2, 1, 3]]
    Vt, Tt, _ = remove_unused_vertices(Vt, Tt)
    Vt, Tt = validate(Vt, Tt, where="tetrahedralize (fTetWild output)")
    log.debug("tetrahedralize: %d surface triangles -> %d vertices, %d tets", len(F), len(Vt), len(Tt))
    return Vt, Tt


_WORKER = """
import json, sys
import numpy as np
import pytetwild
z = np.load("in.npz")
opts = json.loads(open("opts.json").read())
V, T = pytetwild.tetrahedralize(z["V"], z["F"].astype(np.int32), **opts)
np.savez("out.npz", V=np.asarray(V, dtype=np.float64), T=np.asarray(T, dtype=np.int64))
"""


def _run_tetwild(V: np.ndarray, F: np.ndarray, options: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Run ``pytetwild.tetrahedralize`` in a subprocess inside a temporary folder.

    fTetWild writes ``__tracked_surface.stl`` into the working directory and can
    crash the process on bad input; a subprocess with its own working directory
    keeps both away from the caller.
    """
    try:
        json.dumps(options)
    except TypeError as exc:
        raise MeshError(f"tetrahedralize: options must be plain numbers/strings/bools ({exc}).") from exc
    with tempfile.TemporaryDirectory(prefix="singval-tetwild-") as tmp:
        np.savez(Path(tmp) / "in.npz", V=V, F=F)
        (Path(tmp) / "opts.json").write_text(json.dumps(options))
        r = subprocess.run([sys.executable, "-c", _WORKER], cwd=tmp, capture_output=True, text=True,
                           check=False)
        if r.returncode != 0:
            tail = " | ".join((r.stderr or r.stdout).strip().splitlines()[-3:])
            hint = ("bad option for pytetwild.tetrahedralize" if "TypeError" in tail else
                    "check that the surface is closed and free of self-intersections")
            raise MeshError(f"tetrahedralize: fTetWild failed (exit code {r.returncode}: {tail}); {hint}.")
        with np.load(Path(tmp) / "out.npz") as z:
            return z["V"], z["T"]


def default_cache_dir() -> Path:
    """Default cache folder for tetrahedralisations.

    Returns
    -------
    Path
        ``$SINGVAL_CACHE/tets`` if ``SINGVAL_CACHE`` is set, else
        ``$XDG_CACHE_HOME/singval/tets`` or ``~/.cache/singval/tets``.
    """
    root = os.environ.get("SINGVAL_CACHE")
    if root:
        return Path(root).expanduser() / "tets"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "singval" / "tets"


def _cache_key(V: np.ndarray, F: np.ndarray, params: dict[str, Any]) -> str:
    import pytetwild

    h = hashlib.sha256()
    h.update(json.dumps({"v": _CACHE_VERSION, "pytetwild": pytetwild.__version__,
                         "shapes": [V.shape, F.shape], "params": params},
                        sort_keys=True, default=str).encode())
    h.update(np.ascontiguousarray(V, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(F, dtype="<i8").tobytes())
    return h.hexdigest()[:32]


def _atomic_savez(path: Path, **arrays: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_target(path, suffix=".tmp.npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]  # numpy stubs: **kwds of savez typed as allow_pickle
        fh.flush()
        os.fsync(fh.fileno())


def cached_tetrahedralize(V: np.ndarray, F: np.ndarray, edge_length_fac: float = 0.05,
                          cache_dir: str | os.PathLike[str] | None = None, attempt: int = 0,
                          **options: Any) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tetrahedralize` with an on-disk cache keyed by the input's content.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3)
    edge_length_fac : float, default 0.05
    cache_dir : path, optional
        Defaults to :func:`default_cache_dir`.
    attempt : int
        fTetWild is not deterministic: ``attempt > 0`` keys (and computes) another mesh of the same input
        and options, so a caller can retry a mesh it rejected and still read every attempt from the cache.
    **options
        Further :func:`tetrahedralize` options (part of the cache key).

    Returns
    -------
    V : ndarray, shape (n', 3)
    T : ndarray, shape (m, 4), int64
        As :func:`tetrahedralize`; read from the cache when present.
    """
    V, F = _surface(V, F)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    params = {"edge_length_fac": float(edge_length_fac), **options}
    params.pop("num_threads", None)  # does not change the result's meaning
    if attempt:
        params["attempt"] = int(attempt)
    path = folder / f"{_cache_key(V, F, params)}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                Vt, Tt = z["V"].astype(np.float64), z["T"].astype(np.int64)
            log.debug("cached_tetrahedralize: hit %s", path)
            return Vt, Tt
        except Exception as exc:  # noqa: BLE001 - any unreadable cache entry is recomputed
            warnings.warn(f"ignoring unreadable tetrahedralisation cache file {path} ({exc}); "
                          "recomputing it.", stacklevel=2)
    Vt, Tt = tetrahedralize(V, F, edge_length_fac=edge_length_fac, **options)
    try:
        _atomic_savez(path, V=Vt, T=Tt)
    except OSError as exc:
        warnings.warn(f"could not write the tetrahedralisation cache file {path} ({exc}); "
                      "set SINGVAL_CACHE to a writable folder.", stacklevel=2)
    return Vt, Tt
