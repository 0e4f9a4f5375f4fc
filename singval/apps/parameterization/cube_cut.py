"""Cutting a boundary's sphere image along the 12 cube-edge arcs (the first steps of :mod:`.cube`'s layout).

Every boundary edge whose endpoints share no cube face is split at its crossing (or an endpoint close to
the crossing is moved onto the arc), then the triangle holding each cube-corner direction is split at it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from singval.apps.parameterization.cube_faces import _POP, _TOL, face_masks
from singval.apps.parameterization.refine import one_per_tet, split_edges, split_faces
from singval.errors import MeshError


def _crossings(A: NDArray[np.float64], B: NDArray[np.float64]) -> list[tuple[float, int]]:
    """Parameters ``t`` in (0, 1) where the chord ``(1-t) A + t B`` meets a cube-edge arc, with the faces there."""
    out = []
    for i in range(3):
        for j in range(i + 1, 3):
            for si in (1.0, -1.0):
                for sj in (1.0, -1.0):
                    da = si * A[i] - sj * A[j]
                    db = si * B[i] - sj * B[j]
                    if da == db or da * db > 0:
                        continue
                    t = da / (da - db)
                    if not _TOL < t < 1 - _TOL:
                        continue
                    c = (1 - t) * A + t * B
                    k = 3 - i - j
                    if si * c[i] > 0 and abs(c[i]) >= abs(c[k]) * (1 - _TOL):
                        out.append((float(t), int(face_masks(c[None])[0])))
    return sorted(out)


def _cut_edges(V, T, S, mask, snap, stats):
    """Split (or snap) every boundary edge whose endpoints share no cube face; returns the new arrays."""
    from singval.mesh import boundary_faces

    for _ in range(200):
        F = boundary_faces(T)
        E = np.unique(np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
        bad = E[(mask[E[:, 0]] & mask[E[:, 1]]) == 0]
        if bad.size == 0:
            return V, T, S, mask
        chosen = bad[one_per_tet(T, bad, len(V))]
        splits, ts, masks, pts, moved = [], [], [], [], set()

        def try_snap(v: int, w: int, t: float, m: int, S=S, F=F, mask=mask, moved=moved) -> bool:  # this round's
            """Move v's image to the crossing on edge (v, w) at parameter t from v, unless a triangle flips."""
            if _POP[mask[v]] != 1 or v in moved:
                return False
            P = (1 - t) * S[v] + t * S[w]
            old = S[v].copy()
            S[v] = P / np.linalg.norm(P)
            fan = F[(v == F).any(axis=1)]
            if np.any(np.einsum("ij,ij->i", S[fan[:, 0]], np.cross(S[fan[:, 1]], S[fan[:, 2]])) <= 0):
                S[v] = old
                return False
            old_m = mask[v]
            mask[v] = m
            if np.any(_POP[mask[fan[:, 0]] & mask[fan[:, 1]] & mask[fan[:, 2]]] >= 2):  # flat on a cube edge
                S[v], mask[v] = old, old_m
                return False
            moved.add(v)
            stats["snapped"] += 1
            return True

        for a, b in chosen.tolist():
            cr = _crossings(S[a], S[b])
            if not cr:  # numerically tangent: split at the midpoint and look again
                cr = [(0.5, int(face_masks(((S[a] + S[b]) / 2)[None])[0]))]
            t, m = cr[0]
            if t < snap and try_snap(a, b, t, m):
                continue
            t_last, m_last = cr[-1]
            if t_last > 1 - snap and try_snap(b, a, 1 - t_last, m_last):
                continue
            splits.append((a, b))
            ts.append(t)
            masks.append(m)
            pts.append((1 - t) * S[a] + t * S[b])
            moved.update((a, b))  # the split point is on the arc for these images: freeze them this round
        if splits:
            sp_ = np.asarray(splits, dtype=np.int64)
            P = np.asarray(pts)
            V, T = split_edges(V, T, sp_, np.asarray(ts))
            S = np.vstack([S, P / np.linalg.norm(P, axis=1, keepdims=True)])
            mask = np.concatenate([mask, np.asarray(masks, dtype=np.int64)])
            stats["split_boundary_edges"] += len(splits)
    raise MeshError("cutting the boundary along the cube edges did not terminate; the sphere image is degenerate.")


def _insert_corners(V, T, S, mask, stats):
    """Split every boundary triangle whose vertices share no face at the cube corner inside it."""
    from singval.mesh import boundary_faces

    F = boundary_faces(T)
    common = mask[F[:, 0]] & mask[F[:, 1]] & mask[F[:, 2]]
    tris = F[common == 0]
    if len(tris) == 0:
        return V, T, S, mask
    pts, ms, Ss, split = [], [], [], []
    for tri in tris:
        union = int(mask[tri[0]] | mask[tri[1]] | mask[tri[2]])
        if _POP[union] != 3:
            raise MeshError(f"a boundary triangle spans the cube faces {union:06b}; the sphere image is too coarse "
                            "there. Tetrahedralise with a smaller edge_length_fac.")
        c = np.array([1.0 if union >> (2 * ax) & 1 else -1.0 for ax in range(3)]) / np.sqrt(3.0)
        # prefer moving the nearest vertex onto the corner: an old vertex has a larger star than a new one,
        # which spreads the corner's compression (a flat neighbourhood onto an octant) over more tets
        v = int(tri[np.argmax(S[tri] @ c)])
        old_S, old_m = S[v].copy(), mask[v]
        S[v], mask[v] = c, union
        fan = F[(v == F).any(axis=1)]
        ok = np.all(np.einsum("ij,ij->i", S[fan[:, 0]], np.cross(S[fan[:, 1]], S[fan[:, 2]])) > 0)
        ok = ok and np.all(_POP[mask[fan[:, 0]] & mask[fan[:, 1]] & mask[fan[:, 2]]] == 1)
        if ok:
            stats["corner_snaps"] += 1
            continue
        S[v], mask[v] = old_S, old_m
        split.append(tri)
        w = np.linalg.solve(S[tri].T, c)
        if np.any(w <= 0):
            raise MeshError("a cube corner does not fall inside the boundary triangle whose vertices surround it; "
                            "the sphere image is folded there.")
        w = w / w.sum()
        pts.append(w @ V[tri])
        Ss.append(c)
        ms.append(union)
    if not split:
        return V, T, S, mask
    V, T = split_faces(V, T, np.asarray(split), np.asarray(pts))
    stats["corner_splits"] += len(split)
    return V, T, np.vstack([S, np.asarray(Ss)]), np.concatenate([mask, np.asarray(ms, dtype=np.int64)])
