"""The cube ``[-1/2, 1/2]³``'s faces: names, normals, the sphere -> cube map and which faces a direction lies on.

Face ``f = 2·axis + (0 for +, 1 for -)``; a direction's faces are a bit mask (:func:`face_masks`).
Used by the cube layout (:mod:`.cube`) and its cutting step (:mod:`.cube_cut`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["FACE_NAMES", "face_masks", "face_normals", "sphere_to_cube"]

FACE_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
_POP = np.array([bin(i).count("1") for i in range(64)], dtype=np.int64)
_TOL = 1e-9


def face_normals() -> NDArray[np.float64]:
    """Outward unit normals of the 6 faces, shape (6, 3), in :data:`FACE_NAMES` order."""
    N = np.zeros((6, 3))
    for f in range(6):
        N[f, f // 2] = 1.0 if f % 2 == 0 else -1.0
    return N


def sphere_to_cube(S: NDArray[np.float64]) -> NDArray[np.float64]:
    """Tangent-adjusted radial map of unit vectors onto the cube surface ``[-1/2, 1/2]³``.

    On the face of the largest coordinate ``a`` the others are ``(2/π)·atan(s_b/|s_a|)``: continuous
    across the edges, with less area distortion than the plain radial projection.

    Parameters
    ----------
    S : ndarray, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3)
    """
    a = np.argmax(np.abs(S), axis=1)
    major = S[np.arange(len(S)), a]
    out = (2.0 / np.pi) * np.arctan(S / np.abs(major)[:, None])
    out[np.arange(len(S)), a] = 0.5 * np.sign(major)
    return out


def face_masks(S: NDArray[np.float64], tol: float = _TOL) -> NDArray[np.int64]:
    """Bit mask of the cube faces each direction (n, 3) lies on (1 bit inside a face, 2 on an edge, 3 at a corner)."""
    A = np.abs(S)
    top = A.max(axis=1, keepdims=True)
    on = top * (1 - tol) <= A
    mask = np.zeros(len(S), dtype=np.int64)
    for ax in range(3):
        bit = np.where(S[:, ax] >= 0, 1 << (2 * ax), 1 << (2 * ax + 1))
        mask |= np.where(on[:, ax], bit, 0)
    return mask

