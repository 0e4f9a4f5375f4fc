"""Initial rigid (or similarity) alignment: weighted Kabsch/Umeyama and rigid ICP with PCA multi-starts."""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from singval.apps.nonrigid_icp.geometry import ClosestPointIndex, face_normals, vertex_normals
from singval.errors import ShapeError, SingvalError

__all__ = ["Similarity", "kabsch", "rigid_icp", "rigid_align"]

log = logging.getLogger("singval.icp")


@dataclass
class Similarity:
    """``x ↦ scale · R x + t``.

    Attributes
    ----------
    R : ndarray, shape (3, 3)
        Rotation (det +1).
    t : ndarray, shape (3,)
    scale : float
    rms : float
        RMS residual of the alignment that produced it (trimmed correspondences for ICP).
    """

    R: NDArray[np.float64]
    t: NDArray[np.float64]
    scale: float = 1.0
    rms: float = float("nan")

    def apply(self, X: ArrayLike) -> NDArray[np.float64]:
        """Transform points ``X`` (p, 3)."""
        return self.scale * np.asarray(X, dtype=float) @ self.R.T + self.t

    def compose(self, other: Similarity) -> Similarity:
        """``self ∘ other``."""
        return Similarity(self.R @ other.R, self.scale * other.t @ self.R.T + self.t, self.scale * other.scale,
                          self.rms)

    @staticmethod
    def identity() -> Similarity:
        """The identity."""
        return Similarity(np.eye(3), np.zeros(3), 1.0)


def kabsch(P: ArrayLike, Q: ArrayLike, w: ArrayLike | None = None, *, scale: bool = False) -> Similarity:
    """Best rotation (and translation, optional uniform scale) with ``Q ≈ s R P + t`` in weighted least squares.

    Parameters
    ----------
    P, Q : array_like, shape (p, 3)
        Corresponding points.
    w : array_like, shape (p,), optional
        Nonnegative weights (default all 1).
    scale : bool
        Also fit a uniform scale (Umeyama 1991).

    Returns
    -------
    Similarity
    """
    P = np.asarray(P, dtype=float)
    Q = np.asarray(Q, dtype=float)
    if P.shape != Q.shape or P.ndim != 2 or P.shape[1] != 3:
        raise ShapeError(f"kabsch needs two (p, 3) arrays of corresponding points; got {P.shape} and {Q.shape}.")
    wt: NDArray[np.float64] = np.ones(len(P)) if w is None else np.asarray(w, dtype=float).ravel()
    if wt.shape != (len(P),) or np.any(wt < 0) or wt.sum() <= 0:
        raise ShapeError(f"kabsch: weights must be ({len(P)},), nonnegative and not all zero.")
    wt = wt / wt.sum()
    mp, mq = wt @ P, wt @ Q
    X, Y = P - mp, Q - mq
    C = (Y * wt[:, None]).T @ X
    U, S, Vt = np.linalg.svd(C)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / max(wt @ np.sum(X * X, axis=1), 1e-300)) if scale else 1.0
    t = mq - s * R @ mp
    res = Q - (s * P @ R.T + t)
    return Similarity(R, t, s, float(np.sqrt(wt @ np.sum(res * res, axis=1))))


def rigid_icp(P: ArrayLike, target_V: NDArray, target_F: NDArray, init: Similarity | None = None, *,
              scale: bool = False, iters: int = 50, trim: float = 0.9, tol: float = 1e-7,
              source_normals: NDArray | None = None, max_angle: float = 90.0) -> Similarity:
    """Point-to-point rigid ICP of points ``P`` onto a triangle mesh, with trimming.

    Parameters
    ----------
    P : array_like, shape (p, 3)
        Source points (e.g. source vertices).
    target_V, target_F : ndarray, shapes (n, 3), (k, 3)
    init : Similarity, optional
        Starting transform (identity by default).
    scale : bool
        Similarity instead of rigid motion.
    iters : int
    trim : float
        Fraction of the closest pairs kept in each Kabsch step (robust to missing parts).
    tol : float
        Stop when the trimmed RMS changes by less than ``tol`` (relative).
    source_normals : ndarray, shape (p, 3), optional
        With ``max_angle``: reject pairs whose (transformed) source normal and target face
        normal differ by more than ``max_angle`` degrees.
    max_angle : float

    Returns
    -------
    Similarity
        Maps the source points onto the target; ``rms`` is the final trimmed RMS.
    """
    P = np.asarray(P, dtype=float)
    X = init if init is not None else Similarity.identity()
    # (source normals, target face normals) when pairs are filtered by angle
    normals = None if source_normals is None else (source_normals, face_normals(target_V, target_F))
    prev = np.inf
    cos_max = np.cos(np.radians(max_angle))
    index = ClosestPointIndex(target_V, target_F)
    for _ in range(iters):
        Y = X.apply(P)
        cp = index.query(Y)
        keep = np.ones(len(P), dtype=bool)
        if normals is not None:
            src_n, fn = normals
            keep &= np.einsum("ij,ij->i", src_n @ X.R.T, fn[cp.faces]) >= cos_max
        if keep.sum() < 4:
            keep[:] = True
        d = np.where(keep, cp.distance, np.inf)
        cut = np.quantile(d[keep], trim) if trim < 1 else np.inf
        keep &= d <= cut
        step = kabsch(Y[keep], cp.points[keep], scale=scale)
        X = step.compose(X)
        rms = step.rms
        if abs(prev - rms) <= tol * max(rms, 1e-12):
            break
        prev = rms
    X.rms = float(rms)
    return X


def _pca_frames(X: NDArray) -> tuple[NDArray, NDArray]:
    c = X.mean(axis=0)
    _, _, Vt = np.linalg.svd(X - c, full_matrices=False)
    return c, Vt.T  # columns: principal axes


def rigid_align(source_V: ArrayLike, source_F: ArrayLike, target_V: ArrayLike, target_F: ArrayLike, *,
                init: str = "pca", scale: bool = False, iters: int = 50, trim: float = 0.9,
                tie: float = 0.1, max_points: int = 1000, seed: int = 0) -> Similarity:
    """Rigid (or similarity) alignment of a source surface to a target surface.

    Parameters
    ----------
    source_V, source_F : array_like, shapes (n, 3), (k, 3)
    target_V, target_F : array_like, shapes (n', 3), (k', 3)
    init : {"pca", "centroid", "identity"}
        ``"pca"``: rigid ICP from the identity, from the centroid alignment, and from the
        4 proper sign choices of the principal axes; the result with the lowest trimmed
        RMS wins, except that results within ``tie`` (relative) of the best count as equally
        good and the one with the smallest rotation wins among them: near-symmetric shapes
        (a long bone fits about as well turned end to end) are then left the way they were
        given. ``"centroid"``: from the centroid alignment only. ``"identity"``: as given.
    scale : bool
        Fit a uniform scale too.
    iters, trim
        See :func:`rigid_icp`.
    tie : float
        Relative RMS margin within which the smallest rotation is preferred.
    max_points : int
        ICP uses a random subset of at most this many source vertices (fixed ``seed``).
    seed : int

    Returns
    -------
    Similarity
        Maps source points into the target's frame.
    """
    SV = np.asarray(source_V, dtype=float)
    TV = np.asarray(target_V, dtype=float)
    SF = np.asarray(source_F, dtype=np.int64)
    TF = np.asarray(target_F, dtype=np.int64)
    normals = vertex_normals(SV, SF)
    cs, As = _pca_frames(SV)
    if len(SV) > max_points:
        sub = np.random.default_rng(seed).choice(len(SV), size=max_points, replace=False)
        SV, normals = SV[sub], normals[sub]
    ct, At = _pca_frames(TV)
    starts: list[Similarity] = []
    if init in ("pca", "identity"):
        starts.append(Similarity.identity())
    if init in ("pca", "centroid"):
        starts.append(Similarity(np.eye(3), ct - cs, 1.0))
    if init == "pca":
        s0 = 1.0
        if scale:
            s0 = float(np.sqrt(np.mean(np.sum((TV - ct) ** 2, axis=1)) / np.mean(np.sum((SV - cs) ** 2, axis=1))))
        for signs in itertools.product((1.0, -1.0), repeat=2):
            D = np.diag([signs[0], signs[1], signs[0] * signs[1]])
            R = At @ D @ As.T
            if np.linalg.det(R) < 0:
                R = At @ np.diag([signs[0], signs[1], -signs[0] * signs[1]]) @ As.T
            starts.append(Similarity(R, ct - s0 * R @ cs, s0))
    if not starts:
        raise SingvalError(f"rigid_align: unknown init {init!r}; use 'pca', 'centroid' or 'identity'.")
    results = []
    for X0 in starts:
        X = rigid_icp(SV, TV, TF, X0, scale=scale, iters=iters, trim=trim, source_normals=normals)
        angle = float(np.degrees(np.arccos(np.clip((np.trace(X.R) - 1.0) / 2.0, -1.0, 1.0))))
        log.debug("rigid_align start -> trimmed rms %.4g, rotation %.1f deg", X.rms, angle)
        results.append((X, angle))
    best_rms = min(X.rms for X, _ in results)
    close = [(a, i) for i, (X, a) in enumerate(results) if X.rms <= (1.0 + tie) * best_rms]
    return results[min(close)[1]][0]
