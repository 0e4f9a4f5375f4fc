"""Independent checks of rotation results (scipy only): SLERP, a Riemannian mean by gradient descent
with scipy's log/exp, the discrete n-link minimiser, distances to the geodesic between two rotations.

These recompute the facts a rotation run reports from the returned rotations alone, independently
of the app and its solver.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

__all__ = ["quaternions", "angle_deg", "orthogonality_error", "slerp_path", "riemannian_means",
           "geodesic_curve_distance_deg", "border_deviation_deg", "BORDERS"]

BORDERS = {"top": (0, 1), "bottom": (2, 3), "left": (0, 2), "right": (1, 3)}
_BORDERS = BORDERS


def quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[x, y, z, w]`` (scalar last, ``w >= 0``) of rotation matrices.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 4)
    """
    R = np.asarray(R, dtype=float)
    q = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    q[q[:, 3] < 0] *= -1.0
    return np.asarray(q.reshape(*R.shape[:-2], 4), dtype=float)


def angle_deg(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Geodesic angle ``|log(Aᵀ B)|`` in degrees (scipy's ``Rotation.magnitude``), broadcast over stacks.

    Parameters
    ----------
    A, B : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (...)
    """
    A, B = np.broadcast_arrays(np.asarray(A, dtype=float), np.asarray(B, dtype=float))
    shape = A.shape[:-2]
    ra, rb = Rotation.from_matrix(A.reshape(-1, 3, 3)), Rotation.from_matrix(B.reshape(-1, 3, 3))
    return np.asarray(np.degrees((ra.inv() * rb).magnitude()).reshape(shape), dtype=float)


def orthogonality_error(R: np.ndarray) -> tuple[float, float]:
    """``max |RᵀR − I|`` and ``max |det R − 1|`` over a stack (NaN entries ignored)."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    R = R[np.isfinite(R).all(axis=(1, 2))]
    if not len(R):
        return 0.0, 0.0
    orth = float(np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max())
    return orth, float(np.abs(np.linalg.det(R) - 1.0).max())


def slerp_path(Ga: np.ndarray, Gb: np.ndarray, n: int) -> np.ndarray:
    """scipy's Slerp from ``Ga`` to ``Gb`` at ``t = i/n``, shape (n+1, 3, 3)."""
    return np.asarray(Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([Ga, Gb])))(np.arange(n + 1) / n).as_matrix(),
                      dtype=float)


def riemannian_means(R: np.ndarray, W: np.ndarray, *, n_links: int | None = None, max_iter: int = 2000,
                     tol: float = 1e-14) -> tuple[np.ndarray, int, bool]:
    """Weighted means on SO(3) by Riemannian gradient descent with scipy's log/exp, one per weight row.

    Minimises ``Σ_j w_j g(d_j)`` over ``M``, ``d_j = |log(Mᵀ R_j)|``, with ``g(d) = d²`` (the Karcher mean)
    or, for ``n_links = n``, ``g(d) = 4 n² sin²(d / 2n)`` (what a chain of ``n`` equal links measures, so
    the exact minimiser of the discrete problem (22)). The step is the ``g'(d)/2d``-weighted mean of the
    logs ``log(Mᵀ R_j)`` (a fixed-point / Weiszfeld-type iteration), from the chordal mean.

    Parameters
    ----------
    R : ndarray, shape (k, 3, 3)
    W : ndarray, shape (m, k)
        Non-negative weights, each row with a positive sum.
    n_links : int, optional
    max_iter : int
    tol : float
        Stop when every step is below ``tol`` radians.

    Returns
    -------
    means : ndarray, shape (m, 3, 3)
    iterations : int
    converged : bool
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    W = np.atleast_2d(np.asarray(W, dtype=float))
    W = W / W.sum(axis=1, keepdims=True)
    Rs = [Rotation.from_matrix(Rj) for Rj in R]
    M = Rotation.from_matrix((W @ R.reshape(-1, 9)).reshape(-1, 3, 3))  # chordal start (nearest rotation)
    it, converged = 0, False
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
        num = np.zeros((len(W), 3))
        den = np.zeros(len(W))
        Minv = M.inv()
        for j, Rj in enumerate(Rs):
            wj = W[:, j]
            if not np.any(wj > 0):
                continue
            v = (Minv * Rj).as_rotvec()
            d = np.linalg.norm(v, axis=1)
            if n_links is None:
                c = np.ones_like(d)
            else:
                c = np.where(d > 1e-12, n_links * np.sin(d / n_links) / np.maximum(d, 1e-300), 1.0)
            num += (wj * c)[:, None] * v
            den += wj * c
        step = num / den[:, None]
        M = M * Rotation.from_rotvec(step)
        if np.linalg.norm(step, axis=1).max() < tol:
            converged = True
            break
    return M.as_matrix().reshape(-1, 3, 3), it, converged


def geodesic_curve_distance_deg(Q: np.ndarray, Ra: np.ndarray, Rb: np.ndarray, samples: int = 65) -> np.ndarray:
    """Angle (degrees) from each ``Q`` to the closest point of the geodesic arc ``Ra → Rb``.

    Numerical, with scipy's log/exp: the arc is ``P(s) = Ra exp(s φ u)`` (``φ u = log(Raᵀ Rb)``,
    ``s ∈ [0, 1]``); from the best of ``samples`` points, ``s`` is refined by Newton steps on the
    stationarity condition ``u · log(P(s)ᵀ Q) = 0`` (clipped to the arc).

    Parameters
    ----------
    Q : ndarray, shape (m, 3, 3)
    Ra, Rb : ndarray, shape (3, 3)

    Returns
    -------
    ndarray, shape (m,)
    """
    Q = np.asarray(Q, dtype=float).reshape(-1, 3, 3)
    ra = Rotation.from_matrix(Ra)
    w = (ra.inv() * Rotation.from_matrix(Rb)).as_rotvec()
    phi = float(np.linalg.norm(w))
    if phi < 1e-15:
        return angle_deg(Ra[None], Q)
    u = w / phi
    s_grid = np.linspace(0.0, 1.0, samples)
    out = np.empty(len(Q))
    for i, Qi in enumerate(Q):
        M = ra.inv() * Rotation.from_matrix(Qi)  # Raᵀ Q

        def resid(s: float, M: Rotation = M) -> np.ndarray:
            return np.asarray((Rotation.from_rotvec(-s * phi * u) * M).as_rotvec(), dtype=float)

        s = float(s_grid[int(np.argmin([np.linalg.norm(resid(t)) for t in s_grid]))])
        for _ in range(100):
            s_new = float(np.clip(s + float(resid(s) @ u) / phi, 0.0, 1.0))
            done = abs(s_new - s) < 1e-15
            s = s_new
            if done:
                break
        out[i] = np.degrees(np.linalg.norm(resid(s)))
    return out


def border_deviation_deg(grid: np.ndarray, corners: np.ndarray) -> dict[str, dict[str, float]]:
    """Per border (``top`` 0→1, ``bottom`` 2→3, ``left`` 0→2, ``right`` 1→3): the max angle (degrees) of its
    entries to the geodesic curve between its corners (``curve_deg``) and to SLERP at the entry's
    parameter ``u = c/(cols−1)`` or ``v = r/(rows−1)`` (``slerp_deg``), recomputed with scipy.

    Parameters
    ----------
    grid : ndarray, shape (rows, cols, 3, 3)
    corners : ndarray, shape (4, 3, 3)
    """
    G = np.asarray(grid, dtype=float)
    entries = {"top": G[0], "bottom": G[-1], "left": G[:, 0], "right": G[:, -1]}
    out = {}
    for name, (a, b) in _BORDERS.items():
        Q = entries[name]
        ref = Slerp([0.0, 1.0], Rotation.from_matrix(corners[[a, b]]))(np.linspace(0, 1, len(Q))).as_matrix()
        out[name] = {"curve_deg": float(geodesic_curve_distance_deg(Q[1:-1], corners[a], corners[b]).max())
                     if len(Q) > 2 else 0.0,
                     "slerp_deg": float(angle_deg(Q, ref).max())}
    return out
