"""Pieces shared by the mesh applications: handles → constraints, initial maps, certificates, progress rows."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from cvxpy.expressions.leaf import Leaf
from numpy.typing import NDArray

from singval.apps.handles import Handle
from singval.errors import MeshError, SingvalError
from singval.iterate import IterationRecord
from singval.maps import SimplicialMap
from singval.metrics import Certificate, certify

__all__ = ["stack_handles", "harmonic_like_solve", "bounds_for", "value_of", "certify_map", "IterationLog"]


def stack_handles(handles: Sequence[Handle], n: int, d: int) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """All handle vertices and targets, checking ranges and contradicting duplicates.

    Returns
    -------
    idx : ndarray (k,) ; targets : ndarray (k, d)
    """
    if not handles:
        return np.zeros(0, dtype=np.int64), np.zeros((0, d))
    idx = np.concatenate([np.asarray(h.vertices, dtype=np.int64) for h in handles])
    tgt = np.concatenate([np.asarray(h.targets, dtype=float).reshape(-1, d) for h in handles])
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise MeshError(f"A handle refers to vertex {int(idx.max() if idx.max() >= n else idx.min())}, "
                        f"outside 0..{n - 1}.")
    order = np.argsort(idx, kind="stable")
    idx, tgt = idx[order], tgt[order]
    dup = np.flatnonzero(np.diff(idx) == 0)
    if dup.size:
        clash = dup[np.abs(tgt[dup] - tgt[dup + 1]).max(axis=1) > 1e-12]
        if clash.size:
            v = int(idx[clash[0]])
            names = [h.name for h in handles if v in set(np.asarray(h.vertices).tolist())]
            raise SingvalError(f"Vertex {v} is in several handles ({', '.join(names)}) with different targets; "
                               "make the handle selections disjoint.")
        keep = np.ones(idx.size, dtype=bool)
        keep[dup + 1] = False
        idx, tgt = idx[keep], tgt[keep]
    if not np.all(np.isfinite(tgt)):
        raise SingvalError("A handle target is NaN or inf.")
    return idx, tgt


def harmonic_like_solve(H: sp.spmatrix, idx: NDArray[np.int64], targets: NDArray[np.float64], n: int, d: int,
                        fallback: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Minimise ``xᵀ H x`` with the handle vertices fixed: one sparse solve.

    Parameters
    ----------
    H : sparse (n*d, n*d), positive semidefinite
    idx : (k,) handle vertices; targets : (k, d)
    n, d : int
    fallback : (n, d), optional
        Used for vertices H leaves undetermined (e.g. no handles at all).

    Returns
    -------
    ndarray, shape (n, d)
    """
    cols = (idx[:, None] * d + np.arange(d)).ravel()
    x = np.zeros(n * d) if fallback is None else np.asarray(fallback, dtype=float).ravel().copy()
    x[cols] = targets.ravel()
    free = np.setdiff1d(np.arange(n * d), cols)
    if free.size == 0:
        return x.reshape(n, d)
    H = H.tocsr()
    Hff = H[free][:, free].tocsc()
    rhs = -(H[free][:, cols] @ x[cols])
    reg = 1e-12 * max(1.0, abs(Hff.diagonal()).max())
    x[free] = spla.spsolve(Hff + reg * sp.eye(free.size, format="csc"), rhs)
    return x.reshape(n, d)


def bounds_for(constraints: Sequence[tuple[str, float]], A: NDArray[np.float64]) -> dict:
    """The :func:`singval.metrics.certify` bounds that constraints ``(name, k)`` promise for ``A`` (m, d, d).

    Several constraints combine to the tightest bound of each kind. bsi is certified
    with the best global scale ``s* = sqrt(max σmax · min σmin)``, i.e. its isometric
    distortion after dividing by ``s*``, independently of the solver's scale variable.
    """
    out: dict = {}

    def tighten(key: str, value: float, upper: bool) -> None:
        if key not in out:
            out[key] = value
        else:
            out[key] = min(out[key], value) if upper else max(out[key], value)

    for name, k in constraints:
        k = float(k)
        if name == "bcd":
            tighten("distortion", k, True)
        elif name == "bi":
            tighten("sigma_max", k, True)
            tighten("sigma_min", 1.0 / k, False)
        elif name == "bsi":
            s = np.linalg.svd(A, compute_uv=False)
            scale = float(np.sqrt(s[:, 0].max() * max(s[:, -1].min(), 0.0)))
            tighten("sigma_max", scale * k, True)
            tighten("sigma_min", scale / k, False)
        else:
            raise SingvalError(f"Unknown constraint {name!r}; use bi, bsi or bcd.")
        out["orientation"] = True
    return out


def value_of(leaf: Leaf) -> NDArray[np.float64]:
    """The value of a CVXPY variable or parameter as a float array (its shape); an error if it has none.

    A parameter has one from its construction and a variable from the first solve that returned, so a
    missing value means the caller read it too early.
    """
    if leaf.value is None:
        raise SingvalError(f"{leaf.name()} has no value yet (read before a solve set it).")
    return np.asarray(leaf.value, dtype=float)


def certify_map(fmap: SimplicialMap, constraints: Sequence[tuple[str, float]], rtol: float = 1e-4) -> Certificate:
    """Certificate of the map's current positions against the constraints' bounds."""
    A = fmap.differentials()
    return certify(A, rtol=rtol, **bounds_for(constraints, A))


class IterationLog:
    """Collects one row per solve (with the certified distortion at that point) and forwards it to ``progress``."""

    def __init__(self, fmap: SimplicialMap, progress: Callable[[dict], None] | None = None, **fixed) -> None:
        self.fmap = fmap
        self.progress = progress
        self.stop_when: Callable[[dict], bool] | None = None
        self.rows: list[dict] = []
        self.fixed = dict(fixed)
        self.t0 = time.perf_counter()

    def __call__(self, rec: IterationRecord) -> bool:
        row = rec.to_dict()
        row.update(self.fixed)
        if self.fmap.x.value is not None and rec.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            A = self.fmap.differentials()
            s = np.linalg.svd(A, compute_uv=False)
            with np.errstate(divide="ignore"):
                row["max_distortion"] = float(np.max(s[:, 0] / s[:, -1]))
            row["flips"] = int(np.sum(np.linalg.det(A) < 0))
        row["elapsed"] = time.perf_counter() - self.t0
        self.rows.append(row)
        if self.progress is not None:
            self.progress(row)
        return bool(self.stop_when(row)) if self.stop_when is not None else False

    def add(self, **row) -> None:
        """Record a row that did not come from the loop (e.g. an initial linear solve)."""
        row.update(self.fixed)
        row.setdefault("elapsed", time.perf_counter() - self.t0)
        self.rows.append(row)
        if self.progress is not None:
            self.progress(row)
