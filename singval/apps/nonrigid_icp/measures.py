"""What a registration is judged by: isometric distortion, flips, fit and correspondence errors, Hausdorff."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from singval.apps.nonrigid_icp.geometry import closest_points
from singval.mesh import element_differentials, element_volumes

__all__ = ["IsometricDistortion", "isometric_distortion", "surface_distances", "hausdorff",
           "correspondence_error"]


@dataclass
class IsometricDistortion:
    """Isometric distortion of a simplicial map after dividing by the best global scale.

    Attributes
    ----------
    per_element : ndarray, shape (m,)
        ``max(σmax_j / s, s / σmin_j)`` (inf where σmin = 0).
    scale : float
        ``s = sqrt(max σmax · min σmin)``, the scale that minimises the maximum.
    max, mean : float
        Maximum, and volume-weighted mean over the elements.
    flips : int
        Elements with ``det A_j <= 0``.
    """

    per_element: NDArray[np.float64]
    scale: float
    max: float
    mean: float
    flips: int


def isometric_distortion(V: ArrayLike, T: ArrayLike, U: ArrayLike) -> IsometricDistortion:
    """Isometric distortion and flips of the map ``V → U`` of the tet mesh ``(V, T)``.

    Parameters
    ----------
    V : array_like, shape (n, 3)
        Rest positions.
    T : array_like, shape (m, 4)
    U : array_like, shape (n, 3)
        Deformed positions.

    Returns
    -------
    IsometricDistortion
        The bsi certificate's measure (:func:`singval.apps.common.bounds_for`): ``max`` equals
        ``sqrt(max σmax / min σmin)``.
    """
    V = np.asarray(V, dtype=float)
    T = np.asarray(T, dtype=np.int64)
    A = element_differentials(V, T, np.asarray(U, dtype=float))
    s = np.linalg.svd(A, compute_uv=False)
    smax, smin = s[:, 0], s[:, -1]
    scale = float(np.sqrt(smax.max() * max(smin.min(), 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.maximum(smax / scale, np.where(smin > 0, scale / np.where(smin > 0, smin, 1.0), np.inf)) \
            if scale > 0 else np.full(len(T), np.inf)
    vol = element_volumes(V, T, normalize=True)
    flips = int(np.sum(np.linalg.det(A) <= 0))
    mean = float(vol @ per) if np.all(np.isfinite(per)) else float("inf")
    return IsometricDistortion(per, scale, float(per.max()), mean, flips)


def surface_distances(P: ArrayLike, V: NDArray, F: NDArray) -> NDArray[np.float64]:
    """Distance of every point ``P`` (p, 3) to the triangle mesh ``(V, F)``: shape (p,)."""
    return closest_points(np.asarray(P, dtype=float), V, F).distance


def hausdorff(AV: NDArray, AF: NDArray, BV: NDArray, BF: NDArray, *, a_mask: NDArray | None = None) -> float:
    """Symmetric Hausdorff distance between two triangle meshes, over their vertices.

    Parameters
    ----------
    AV, AF, BV, BF : ndarray
        The meshes (vertices (n, 3), triangles (k, 3)).
    a_mask : ndarray of bool, shape (len(AV),), optional
        Only these vertices of A count in the A → B direction (e.g. the part of the source
        the target observes); B → A still measures to all of A.

    Returns
    -------
    float
    """
    PA = AV if a_mask is None else AV[a_mask]
    ab = surface_distances(PA, BV, BF).max(initial=0.0)
    ba = surface_distances(BV, AV, AF).max(initial=0.0)
    return float(max(ab, ba))


def correspondence_error(deformed: ArrayLike, truth: ArrayLike) -> NDArray[np.float64]:
    """Per-point distance between the registered source points and their true images, shape (p,)."""
    return np.linalg.norm(np.asarray(deformed, dtype=float) - np.asarray(truth, dtype=float), axis=1)
