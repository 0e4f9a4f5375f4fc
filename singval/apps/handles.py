"""Handles: vertices selected by index or by a box in rest coordinates, moved by a rigid transform."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from singval.errors import MeshError, ShapeError

__all__ = ["Handle", "select_vertices", "rotation_matrix", "rigid_targets"]


@dataclass(frozen=True)
class Handle:
    """Vertices held at target positions.

    Attributes
    ----------
    vertices : ndarray, shape (k,), int64
    targets : ndarray, shape (k, d)
    name : str
    """

    vertices: NDArray[np.int64]
    targets: NDArray[np.float64]
    name: str = "handle"


def select_vertices(V: ArrayLike, *, indices: ArrayLike | None = None,
                    box: tuple[Any, Any] | None = None, name: str = "handle") -> NDArray[np.int64]:
    """Vertex indices given directly or by an axis-aligned box ``[lo, hi]`` (inclusive) in rest coordinates.

    Parameters
    ----------
    V : array_like, shape (n, d)
    indices : array_like of int, optional
    box : (lo, hi), each array_like (d,), optional; ``None`` entries mean unbounded
    name : str
        Used in error messages.

    Returns
    -------
    ndarray, shape (k,), int64, sorted and unique

    Raises
    ------
    MeshError
        Out-of-range indices or an empty selection.
    """
    V = np.asarray(V, dtype=float)
    n, d = V.shape
    if (indices is None) == (box is None):
        raise ShapeError(f"{name}: give exactly one of 'vertices' (indices) or 'box'.")
    if indices is not None:
        idx = np.unique(np.asarray(indices, dtype=np.int64).ravel())
        bad = idx[(idx < 0) | (idx >= n)]
        if bad.size:
            raise MeshError(f"{name}: vertex index {int(bad[0])} is out of range 0..{n - 1} ({bad.size} bad).")
    else:
        assert box is not None  # exactly one of indices and box (checked above)
        lo, hi = _box_corner(box[0], d, -np.inf), _box_corner(box[1], d, np.inf)
        idx = np.flatnonzero(np.all((lo - 1e-9 <= V) & (hi + 1e-9 >= V), axis=1))
    if idx.size == 0:
        raise MeshError(f"{name}: the selection contains no vertex (box {box}); widen it or check the mesh's extent "
                        f"{V.min(0).tolist()} .. {V.max(0).tolist()}.")
    return idx


def _box_corner(corner: Any, d: int, open_value: float) -> NDArray[np.float64]:
    """A box corner broadcast to ``d`` coordinates, ``None`` entries open (``open_value``)."""
    return np.array([open_value if v is None else v for v in np.broadcast_to(np.asarray(corner, dtype=object), (d,))],
                    dtype=np.float64)


def rotation_matrix(d: int, spec: Sequence[tuple[str | ArrayLike, float]] | ArrayLike | None) -> NDArray[np.float64]:
    """A rotation from a list of ``(axis, degrees)`` applied in order, or a matrix.

    Parameters
    ----------
    d : int
        2 or 3. In 2D the axis is ignored (rotation in the plane).
    spec : sequence of (axis, degrees) or array (d, d) or None
        Axis ``"x"``, ``"y"``, ``"z"`` or a 3-vector.

    Returns
    -------
    ndarray, shape (d, d)
    """
    if spec is None:
        return np.eye(d)
    arr = np.asarray(spec, dtype=object)
    if arr.shape == (d, d):
        M = np.asarray(spec, dtype=float)
        if not np.allclose(M.T @ M, np.eye(d), atol=1e-6) or np.linalg.det(M) <= 0:
            raise ShapeError("A handle's rotation matrix must be a rotation (orthogonal, det +1).")
        return M
    R = np.eye(d)
    for axis, deg in cast(Sequence[tuple[Any, float]], spec):
        t = np.radians(float(deg))
        if d == 2:
            step = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        else:
            if isinstance(axis, str):
                if axis.lower() not in ("x", "y", "z"):
                    raise ShapeError(f"Unknown rotation axis {axis!r}; use x, y, z or a 3-vector.")
                vec = np.eye(3)["xyz".index(axis.lower())]
            else:
                vec = np.asarray(axis, dtype=float)
                if vec.shape != (3,) or np.linalg.norm(vec) == 0:
                    raise ShapeError(f"A rotation axis must be x, y, z or a nonzero 3-vector; got {axis!r}.")
                vec = vec / np.linalg.norm(vec)
            step = Rotation.from_rotvec(t * vec).as_matrix()
        R = step @ R
    return R


def rigid_targets(P: ArrayLike, *, rotation: ArrayLike | None = None, center: ArrayLike | None = None,
                  translation: ArrayLike | None = None) -> NDArray[np.float64]:
    """Targets ``R (p - c) + c + t`` of points ``P``.

    Parameters
    ----------
    P : array_like, shape (k, d)
    rotation : array_like, shape (d, d), optional
    center : array_like, shape (d,), optional
        Defaults to the centroid of ``P``.
    translation : array_like, shape (d,), optional

    Returns
    -------
    ndarray, shape (k, d)
    """
    P = np.asarray(P, dtype=float)
    d = P.shape[1]
    R = np.eye(d) if rotation is None else np.asarray(rotation, dtype=float)
    c = P.mean(axis=0) if center is None else np.asarray(center, dtype=float)
    t = np.zeros(d) if translation is None else np.asarray(translation, dtype=float)
    if R.shape != (d, d) or c.shape != (d,) or t.shape != (d,):
        raise ShapeError(f"Handle transform shapes must be rotation ({d},{d}), center ({d},), translation ({d},).")
    return (P - c) @ R.T + c + t
