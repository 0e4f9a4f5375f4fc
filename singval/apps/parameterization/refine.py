"""Local refinements of a tet mesh: edge splits, face splits, edge-star re-triangulation.

All keep every tet positively oriented (new vertices lie strictly inside the split simplex or
the re-triangulated star) and the mesh conforming. Faces of a face (cube-face) mask are bit masks
per vertex, as in :mod:`.cube`.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from singval.errors import MeshError

__all__ = ["one_per_tet", "refine_flat_simplices", "restar_seam_edges", "split_edges", "split_faces"]

log = logging.getLogger("singval.parameterization")

_OUT = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])  # outward faces of a positive tet
_PAIRS = [(i, j) for i in range(4) for j in range(i + 1, 4)]


def _incidence(T: NDArray[np.int64], n: int) -> sp.csr_matrix:
    return sp.csr_matrix((np.ones(T.size), (T.ravel(), np.repeat(np.arange(len(T)), 4))), shape=(n, len(T)))


def one_per_tet(T: NDArray[np.int64], simplices: NDArray[np.int64], n: int) -> NDArray[np.int64]:
    """Indices of a subset of ``simplices`` (k, 2 or 3) such that no tet holds two of them (greedy).

    Parameters
    ----------
    T : ndarray, shape (m, 4)
    simplices : ndarray, shape (k, 2) or (k, 3)
        Edges or triangles (vertex indices).
    n : int
        Number of vertices.

    Returns
    -------
    ndarray, shape (k',)
    """
    if len(simplices) == 0:
        return np.zeros(0, dtype=np.int64)
    inc = _incidence(T, n)
    both = inc[simplices[:, 0]]
    for c in range(1, simplices.shape[1]):
        both = both.multiply(inc[simplices[:, c]])
    both = both.tocsr()
    used = np.zeros(len(T), dtype=bool)
    chosen = []
    for e in range(len(simplices)):
        rows = both.indices[both.indptr[e]:both.indptr[e + 1]]
        if used[rows].any():
            continue
        used[rows] = True
        chosen.append(e)
    return np.asarray(chosen, dtype=np.int64)


def split_edges(V: NDArray[np.float64], T: NDArray[np.int64], edges: NDArray[np.int64],
                t: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Split edges ``(a, b)`` at ``(1 - t) a + t b`` (midpoints by default); no tet may hold two of them.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
    edges : ndarray, shape (k, 2)
    t : ndarray, shape (k,), optional
        Split parameters in (0, 1).

    Returns
    -------
    V : ndarray, shape (n + k, 3)
        New vertex ``n + i`` on edge ``i``.
    T : ndarray, shape (m', 4)
    """
    n = len(V)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    t = np.full(len(edges), 0.5) if t is None else np.asarray(t, dtype=float)
    V = np.vstack([V, (1 - t)[:, None] * V[edges[:, 0]] + t[:, None] * V[edges[:, 1]]])
    N = n + len(edges)
    lo, hi = np.minimum(edges[:, 0], edges[:, 1]), np.maximum(edges[:, 0], edges[:, 1])
    lookup = dict(zip((lo * N + hi).tolist(), range(n, N), strict=False))
    out, drop = [], np.zeros(len(T), dtype=bool)
    for i, j in _PAIRS:
        k = np.minimum(T[:, i], T[:, j]) * N + np.maximum(T[:, i], T[:, j])
        hit = np.flatnonzero(np.isin(k, list(lookup)) & ~drop)
        if hit.size == 0:
            continue
        m = np.array([lookup[int(x)] for x in k[hit]], dtype=np.int64)
        t1 = T[hit].copy()
        t1[:, j] = m  # each child replaces one endpoint: same orientation as the parent
        t2 = T[hit].copy()
        t2[:, i] = m
        out += [t1, t2]
        drop[hit] = True
    return V, np.vstack([T[~drop]] + out).astype(np.int64)


def split_faces(V: NDArray[np.float64], T: NDArray[np.int64], faces: NDArray[np.int64],
                points: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Split triangles at a point inside each (centroids by default); every tet holding one becomes 3 tets.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
    faces : ndarray, shape (k, 3)
        Interior or boundary faces; no tet may hold two of them.
    points : ndarray, shape (k, 3), optional

    Returns
    -------
    V : ndarray, shape (n + k, 3)
    T : ndarray, shape (m', 4)
    """
    n = len(V)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    V = np.vstack([V, V[faces].mean(axis=1) if points is None else points])
    lookup = {tuple(f): n + i for i, f in enumerate(np.sort(faces, axis=1).tolist())}
    out, drop = [], np.zeros(len(T), dtype=bool)
    for opp in range(4):
        loc = [c for c in range(4) if c != opp]
        fk = np.sort(T[:, loc], axis=1)
        cand = np.flatnonzero(np.isin(fk[:, 0], faces.ravel()) & ~drop)
        for r in cand:
            c = lookup.get(tuple(fk[r].tolist()))
            if c is None:
                continue
            for q in loc:  # replace each vertex of the face by the new point in turn
                row = T[r].copy()
                row[q] = c
                out.append(row)
            drop[r] = True
    return V, np.vstack([T[~drop]] + ([np.asarray(out)] if out else [])).astype(np.int64)


def _restar(V: NDArray[np.float64], T: NDArray[np.int64], fan: NDArray[np.int64], a: int, b: int
            ) -> tuple[NDArray[np.float64], NDArray[np.int64]] | None:
    """A new vertex (3,) and tets (k, 4) (column 0: the new vertex, to be numbered) re-triangulating the
    tets ``fan`` around edge (a, b) as a star; None if no tried point sees every face."""
    faces = T[fan][:, _OUT].reshape(-1, 3)  # outward faces of the fan's tets
    _, inv, cnt = np.unique(np.sort(faces, axis=1), axis=0, return_inverse=True, return_counts=True)
    outer = faces[cnt[inv.ravel()] == 1]
    mid = 0.5 * (V[a] + V[b])
    link = np.setdiff1d(np.unique(T[fan]), [a, b])
    towards = V[link].mean(axis=0) - mid
    for eps in (0.5, 0.3, 0.15, 0.05, 0.02):
        m = mid + eps * towards
        # tet (m, f0, f1, f2) is positive when m lies on the inner side of the outward face (f0, f1, f2)
        vol = np.linalg.det(np.stack([V[outer[:, c]] - m for c in range(3)], axis=1))
        if np.all(vol > 1e-6 * np.abs(vol).max()):
            return m, np.column_stack([np.full(len(outer), -1), outer])
    return None


def restar_seam_edges(V: NDArray[np.float64], T: NDArray[np.int64], seams: NDArray[np.int64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.int64], int]:
    """Re-triangulate the tets around seam edges so that each tet holding a seam edge has a boundary face.

    On a cube edge, a tet holding the seam edge ``ab`` is oriented by the angular order, around the
    edge line, of its two other vertices; with two interior vertices in one tet these orders can
    contradict each other along the edge (the rest seam is curved, the cube edge straight) and then
    no positively oriented map exists. After re-triangulating the edge's star from one new interior
    vertex ``m``, the only tets holding ``ab`` are ``(m, a, b, p)`` with ``p`` on one of the two faces,
    whose order is always satisfiable. Stars of exactly two tets already have this form.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
    seams : ndarray, shape (s, 2)
        Boundary edges between triangles on different cube faces.

    Returns
    -------
    V, T : the refined mesh (new vertices are interior)
    count : int
        Seam edges re-triangulated.
    """
    count = 0
    pending = np.asarray(seams, dtype=np.int64).reshape(-1, 2)
    for _ in range(20):
        if pending.size == 0:
            break
        inc = _incidence(T, len(V))
        both = inc[pending[:, 0]].multiply(inc[pending[:, 1]]).tocsr()
        used = np.zeros(len(T), dtype=bool)
        new_V, new_T, drop, later = [], [], [], []
        k = len(V)
        for e in range(len(pending)):
            fan = both.indices[both.indptr[e]:both.indptr[e + 1]]
            if fan.size in (0, 2):
                continue
            if used[fan].any():
                later.append(e)
                continue
            out = _restar(V, T, fan, int(pending[e, 0]), int(pending[e, 1]))
            if out is None:
                log.warning("restar_seam_edges: the star of seam edge %s is not star-shaped from any tried point; "
                            "left as it is", pending[e].tolist())
                continue
            m_pos, tets = out
            tets[:, 0] = k
            k += 1
            used[fan] = True
            new_V.append(m_pos)
            new_T.append(tets)
            drop.append(fan)
        if new_V:
            keep = np.ones(len(T), dtype=bool)
            keep[np.concatenate(drop)] = False
            V = np.vstack([V, np.asarray(new_V)])
            T = np.vstack([T[keep]] + new_T).astype(np.int64)
            count += len(new_V)
        pending = pending[later]
    return V, T, count


def refine_flat_simplices(V: NDArray[np.float64], T: NDArray[np.int64], mask: NDArray[np.int64],
                          max_rounds: int = 20) -> tuple[NDArray[np.float64], NDArray[np.int64], dict]:
    """Split interior edges and faces whose vertices all lie on one cube face.

    Such a simplex would lie flat in the face plane with tets on both sides: no positively oriented
    map exists. Interior edges are split at their midpoints, interior faces at their centroids.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)
        Positively oriented tets.
    mask : ndarray, shape (n,)
        Cube-face bit mask per vertex; 0 for interior vertices.

    Returns
    -------
    V : ndarray, shape (n', 3)
    T : ndarray, shape (m', 4)
        Refined mesh; vertices ``n..n'-1`` are new interior vertices.
    stats : dict
        ``split_edges``, ``split_faces``.
    """
    from singval.mesh import boundary_faces, unique_edges

    stats = {"split_edges": 0, "split_faces": 0}
    F = boundary_faces(T)
    bE = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    for _ in range(max_rounds):
        n = len(V)
        mk = np.zeros(n, dtype=np.int64)
        mk[: len(mask)] = mask
        E = unique_edges(T)
        bkeys = np.unique(bE[:, 0] * n + bE[:, 1])
        bad = E[((mk[E[:, 0]] & mk[E[:, 1]]) != 0) & ~np.isin(E[:, 0] * n + E[:, 1], bkeys)]
        if bad.size:
            chosen = bad[one_per_tet(T, bad, n)]
            V, T = split_edges(V, T, chosen)
            stats["split_edges"] += len(chosen)
            continue
        faces = np.sort(T[:, _OUT].reshape(-1, 3), axis=1)
        flat = (mk[faces[:, 0]] & mk[faces[:, 1]] & mk[faces[:, 2]]) != 0
        cand, counts = np.unique(faces[flat], axis=0, return_counts=True)
        cand = cand[counts == 2]  # interior: shared by two tets
        if cand.size == 0:
            return V, T, stats
        chosen = cand[one_per_tet(T, cand, n)]
        V, T = split_faces(V, T, chosen)
        stats["split_faces"] += len(chosen)
    raise MeshError(f"refine_flat_simplices: flat interior simplices remain after {max_rounds} rounds.")
