"""Batched rotations: det-corrected polar decomposition, projection to SO(d),
geodesic angles. numpy only (no CVXPY here, see DESIGN.md's layers)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from singval.errors import ParameterValueError, ShapeError
from singval.memo import keep as keep_result

__all__ = ["polar", "project_to_rotations", "geodesic_angle", "is_rotation", "rotation_defects"]


def _as_square_stack(A: ArrayLike, name: str = "A") -> NDArray[np.float64]:
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ShapeError(f"{name} must be a square matrix (d, d) or a stack (..., d, d); got shape {A.shape}.")
    if not np.isfinite(A).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(A))[0])
        raise ParameterValueError(f"{name} holds NaN or inf (first at index {bad}); give finite matrices.")
    return A


def polar(A: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Det-corrected polar decomposition ``A = R S`` of one matrix or a stack.

    Parameters
    ----------
    A : array_like, shape (..., d, d)

    Returns
    -------
    R : ndarray, shape (..., d, d)
        Rotations (``R^T R = I``, ``det R = +1``): the closest rotation to ``A``.
    S : ndarray, shape (..., d, d)
        Symmetric, ``S = R^T A``. Positive semidefinite when ``det A >= 0``;
        otherwise its smallest eigenvalue is ``-sigma_min(A)``.
    """
    R, s, Vt = _rotation_factor(_as_square_stack(A))
    S = np.swapaxes(Vt, -1, -2) @ (s[..., :, None] * Vt)
    return R, S


def _rotation_factor(A: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                      NDArray[np.float64]]:
    """``(R, s, Vᵀ)`` of the det-corrected polar decomposition of ``A`` (..., d, d): ``A = R V diag(s) Vᵀ``, the
    last entry of ``s`` carrying the sign of ``det A``."""
    U, s, Vt = np.linalg.svd(A)
    keep_result("svd", s, A)  # the loop's bound check after a re-anchoring takes the same singular values
    det = np.linalg.det(U @ Vt)
    sign = np.where(det < 0, -1.0, 1.0)
    U = U.copy()
    U[..., :, -1] *= sign[..., None]
    s = s.copy()
    s[..., -1] *= sign
    return U @ Vt, s, Vt


def project_to_rotations(A: ArrayLike) -> NDArray[np.float64]:
    """Closest rotation(s) in the Frobenius norm (the rotation factor of :func:`polar`).

    Parameters
    ----------
    A : array_like, shape (..., d, d)

    Returns
    -------
    ndarray, shape (..., d, d)

    Notes
    -----
    Large (m, 3, 3) stacks (from 20,000 matrices, with numba) take the parallel pass of
    :func:`singval.linalg3.rotations3` instead of numpy's SVD: the re-anchoring of a 972,000-tet map took
    3.1 s per iteration here (numpy's full SVD 2.5 s). That path does not leave numpy's singular values in
    :mod:`singval.memo`, so the loop's bound check after a re-anchoring takes its own (values only, 1.4 s).
    """
    A = _as_square_stack(A)
    from singval.linalg3 import rotations3  # numba: imported on first use

    fast = rotations3(A)
    if fast is not None:
        return fast
    return _rotation_factor(A)[0]  # without polar's S (two more products per matrix)


def geodesic_angle(R1: ArrayLike, R2: ArrayLike) -> NDArray[np.float64]:
    """Geodesic distance on SO(3) (the rotation angle of ``R1^T R2``), in radians.

    For d = 2 it is the absolute in-plane angle. Inputs broadcast.

    Parameters
    ----------
    R1, R2 : array_like, shape (..., d, d), d in {2, 3}

    Returns
    -------
    ndarray, shape (...)
        Angles in ``[0, pi]``.
    """
    R1 = _as_square_stack(R1, "R1")
    R2 = _as_square_stack(R2, "R2")
    d = R1.shape[-1]
    if d not in (2, 3) or R2.shape[-1] != d:
        raise ShapeError(f"geodesic_angle needs 2x2 or 3x3 rotations of the same size; got {R1.shape} and {R2.shape}.")
    Q = np.swapaxes(R1, -1, -2) @ R2
    if d == 2:
        return np.abs(np.arctan2(Q[..., 1, 0], Q[..., 0, 0]))
    # The angle from the skew part (accurate near 0) and the trace (accurate near pi).
    skew = np.stack([Q[..., 2, 1] - Q[..., 1, 2], Q[..., 0, 2] - Q[..., 2, 0], Q[..., 1, 0] - Q[..., 0, 1]], -1)
    sin2 = 0.5 * np.linalg.norm(skew, axis=-1)
    cos_ = 0.5 * (np.trace(Q, axis1=-2, axis2=-1) - 1.0)
    return np.asarray(np.arctan2(sin2, cos_), dtype=np.float64)


def rotation_defects(R: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """How far each matrix is from a rotation: ``max |RᵀR − I|`` and ``det R``.

    A matrix is a rotation within ``atol`` when the first is ``<= atol`` and ``|det R − 1| <= atol``
    (the rotation apps' input test and the config's ``matrix:`` check, ``singval.options.ROTATION_ATOL``).

    Parameters
    ----------
    R : array_like, shape (..., d, d)

    Returns
    -------
    orth : ndarray, shape (...)
    det : ndarray, shape (...)
    """
    R = _as_square_stack(R, "R")
    d = R.shape[-1]
    orth = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(d)).max(axis=(-2, -1))
    return np.asarray(orth, dtype=float), np.asarray(np.linalg.det(R), dtype=float)


def is_rotation(R: ArrayLike, atol: float = 1e-6) -> NDArray[np.bool_]:
    """Whether each matrix is a rotation: ``R^T R = I`` within ``atol`` and ``det R > 0``.

    Parameters
    ----------
    R : array_like, shape (..., d, d)
    atol : float

    Returns
    -------
    ndarray of bool, shape (...)
    """
    err, det = rotation_defects(R)
    return np.asarray((err <= atol) & (det > 0), dtype=np.bool_)
