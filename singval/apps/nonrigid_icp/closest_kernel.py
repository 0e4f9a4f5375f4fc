"""numba kernel of :func:`singval.apps.nonrigid_icp.geometry.closest_points`: the exact point–triangle
projection of every (query, candidate face) pair, keeping each query's nearest.

The same candidates and the same projection (Ericson, *Real-Time Collision Detection*, §5.1.5) as the
vectorised numpy path, which stays the reference and the fallback without numba. A tie in distance goes
to the lowest face index, as in the numpy path. (A degenerate triangle, whose barycentrics are not finite,
gets 1/3 each here, where the numpy path replaces only its NaN entries.) Rigid ICP's 300 calls on the bone
pair (1,000 points, 1,595 triangles): 25 ms per call in numpy, most of it in temporaries of the ~40
candidate pairs per point; 6.4 ms here, of which the two kd-tree queries are about half.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from singval import linalg3

if linalg3.AVAILABLE:
    import numba as nb

__all__ = ["AVAILABLE", "nearest_on_candidates"]

AVAILABLE = linalg3.AVAILABLE

if AVAILABLE:

    @nb.njit(cache=True, inline="always")
    def _dot(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
        return a0 * b0 + a1 * b1 + a2 * b2

    @nb.njit(cache=True)
    def _project(p: NDArray, a: NDArray, b: NDArray, c: NDArray, out: NDArray) -> None:
        """Barycentrics ``out`` (3,) of the point of triangle ``(a, b, c)`` closest to ``p`` (all (3,))."""
        ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        ac0, ac1, ac2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        d1 = _dot(ab0, ab1, ab2, p[0] - a[0], p[1] - a[1], p[2] - a[2])
        d2 = _dot(ac0, ac1, ac2, p[0] - a[0], p[1] - a[1], p[2] - a[2])
        d3 = _dot(ab0, ab1, ab2, p[0] - b[0], p[1] - b[1], p[2] - b[2])
        d4 = _dot(ac0, ac1, ac2, p[0] - b[0], p[1] - b[1], p[2] - b[2])
        d5 = _dot(ab0, ab1, ab2, p[0] - c[0], p[1] - c[1], p[2] - c[2])
        d6 = _dot(ac0, ac1, ac2, p[0] - c[0], p[1] - c[1], p[2] - c[2])
        va = d3 * d6 - d5 * d4
        vb = d5 * d2 - d1 * d6
        vc = d1 * d4 - d3 * d2
        u, v, w = 0.0, 0.0, 0.0
        if d1 <= 0.0 and d2 <= 0.0:
            u = 1.0  # vertex a
        elif d3 >= 0.0 and d4 <= d3:
            v = 1.0  # vertex b
        elif vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            t = d1 / (d1 - d3)  # edge ab
            u, v = 1.0 - t, t
        elif d6 >= 0.0 and d5 <= d6:
            w = 1.0  # vertex c
        elif vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            t = d2 / (d2 - d6)  # edge ac
            u, w = 1.0 - t, t
        elif va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            t = (d4 - d3) / ((d4 - d3) + (d5 - d6))  # edge bc
            v, w = 1.0 - t, t
        else:
            den = va + vb + vc  # interior
            v = vb / den
            w = vc / den
            u = 1.0 - v - w
        if not (np.isfinite(u) and np.isfinite(v) and np.isfinite(w)):
            u = v = w = 1.0 / 3.0  # a degenerate triangle (as the numpy path's nan_to_num)
        out[0], out[1], out[2] = u, v, w

    @nb.njit(cache=True)
    def _nearest(P: NDArray, V: NDArray, F: NDArray, vf_ptr: NDArray, vf_idx: NDArray, vi: NDArray,
                 fi: NDArray, pts: NDArray, faces: NDArray, bary: NDArray, dist: NDArray) -> None:
        bc = np.empty(3)
        q = np.empty(3)
        for i in range(P.shape[0]):
            best = np.inf
            best_f = -1
            n_cand = vi.shape[1] + fi.shape[1]
            for j in range(n_cand):
                if j < vi.shape[1]:
                    vtx = vi[i, j]
                    lo, hi = vf_ptr[vtx], vf_ptr[vtx + 1]
                else:
                    lo, hi = 0, 1  # one face: the (j - kv)-th nearest centroid
                for r in range(lo, hi):
                    f = vf_idx[r] if j < vi.shape[1] else fi[i, j - vi.shape[1]]
                    a, b, c = V[F[f, 0]], V[F[f, 1]], V[F[f, 2]]
                    _project(P[i], a, b, c, bc)
                    d2 = 0.0
                    for k in range(3):
                        q[k] = bc[0] * a[k] + bc[1] * b[k] + bc[2] * c[k]
                        d2 += (q[k] - P[i, k]) ** 2
                    if d2 < best or (d2 == best and f < best_f):
                        best, best_f = d2, f
                        pts[i, 0], pts[i, 1], pts[i, 2] = q[0], q[1], q[2]
                        bary[i, 0], bary[i, 1], bary[i, 2] = bc[0], bc[1], bc[2]
            faces[i] = best_f
            dist[i] = np.sqrt(best)


def nearest_on_candidates(P: NDArray, V: NDArray, F: NDArray, vf_ptr: NDArray, vf_idx: NDArray,
                          vi: NDArray, fi: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Each query's nearest point over its candidate faces.

    Parameters
    ----------
    P : ndarray, shape (q, 3)
        Query points.
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3), int64
    vf_ptr, vf_idx : ndarray of int64
        Faces around each vertex (CSR: vertex ``v``'s faces are ``vf_idx[vf_ptr[v]:vf_ptr[v + 1]]``).
    vi : ndarray, shape (q, kv), int64
        Each query's nearest vertices (their faces are candidates).
    fi : ndarray, shape (q, kf), int64
        Each query's faces with the nearest centroids.

    Returns
    -------
    points (q, 3), faces (q,) int64, barycentrics (q, 3), distances (q,)
    """
    q = len(P)
    pts, bary = np.empty((q, 3)), np.empty((q, 3))
    faces, dist = np.empty(q, dtype=np.int64), np.empty(q)
    _nearest(np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(V, dtype=np.float64),
             np.ascontiguousarray(F, dtype=np.int64), vf_ptr, vf_idx, np.ascontiguousarray(vi, dtype=np.int64),
             np.ascontiguousarray(fi, dtype=np.int64), pts, faces, bary, dist)
    return pts, faces, bary, dist
