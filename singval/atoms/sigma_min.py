"""``sigma_min``: the anchored concave minorant ``λmin(sym(Rᵀ A)) ≤ σmin(A)`` (paper §4.2)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from singval.atoms._bounds import check_bound
from singval.atoms._stack import MatrixStackAtom, check_square_stack
from singval.atoms.anchor import Anchor
from singval.errors import ShapeError
from singval.memo import remembered

__all__ = ["SigmaMin", "sigma_min", "anchored_minorant"]


def anchored_minorant(A: ArrayLike, R: ArrayLike) -> np.ndarray:
    """``λmin(sym(Rᵀ A))`` for numeric stacks.

    Parameters
    ----------
    A, R : array_like, shape (..., d, d)

    Returns
    -------
    ndarray, shape (...)
        Never larger than ``σmin(A)``; equal when ``R`` is the polar rotation of ``A``
        and ``det A >= 0``.
    """
    A = np.asarray(A, dtype=float)
    R = np.asarray(R, dtype=float)
    B = np.swapaxes(R, -1, -2) @ A
    return np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, -1, -2)))[..., 0]


class SigmaMin(MatrixStackAtom):
    """Anchored minorant of the smallest singular value, concave.

    ``SigmaMin(A, R)`` is ``λmin(sym(Rᵀ A))`` for the current value of the
    :class:`Anchor` ``R``; ``sigma_min(A) >= γ`` then means ``A ∈ R·C_γ``, a
    maximal convex subset of ``{σmin(A) ≥ γ, det A ≥ 0}``. Singval's solve
    re-anchors ``R`` to the polar rotation of ``A`` after every solve.
    """

    CONVEX = False
    SIGN = (False, False)  # either sign

    def __init__(self, A: cp.Expression, anchor: Anchor) -> None:
        self.anchor = anchor
        super().__init__(A)

    def validate_arguments(self) -> None:
        check_square_stack(self.args[0], "sigma_min")
        if not isinstance(self.anchor, Anchor):
            raise ShapeError(f"sigma_min needs a singval Anchor; got {type(self.anchor).__name__}.")
        if tuple(self.anchor.shape) != tuple(self.args[0].shape):
            raise ShapeError(
                f"sigma_min: anchor of shape {self.anchor.shape} does not match the expression's shape "
                f"{self.args[0].shape}."
            )
        super().validate_arguments()

    def get_data(self) -> list[Anchor]:  # type: ignore[override]  # cvxpy annotates the base as -> None
        return [self.anchor]

    def numeric(self, values: list[np.ndarray]) -> np.ndarray:
        """``λmin(sym(Rᵀ A))`` for the anchor's value ``R``, shape ``()`` or ``(m,)``; remembered by the content of
        ``A`` and ``R`` (:mod:`singval.memo`: the loop's bound check reads it per constraint and per ``value``)."""
        R = self.anchor.value
        assert R is not None  # an Anchor always holds rotations (its value setter refuses None)
        out: np.ndarray = remembered("minorant", anchored_minorant, values[0], R).copy()
        return out

    def __ge__(self, other: object) -> cp.constraints.Inequality:
        check_bound(other, "sigma_min", ">=")
        out: cp.constraints.Inequality = super().__ge__(other)
        return out


def sigma_min(A: cp.Expression, anchor: Anchor | ArrayLike | None = None) -> SigmaMin:
    """Anchored concave minorant of the smallest singular value of ``A``.

    Parameters
    ----------
    A : cvxpy.Expression, shape (d, d) or (m, d, d)
        Affine in the variables for DCP use.
    anchor : Anchor or array_like of rotations, optional
        The anchor rotation(s), shape like ``A``. A new identity :class:`Anchor`
        is made when omitted; an array becomes the initial value of a new one.
        The anchor is bound to ``A`` so the loop can re-anchor it.

    Returns
    -------
    SigmaMin
        Expression of shape ``()`` or ``(m,)``. Use as ``sigma_min(A) >= gamma``
        or where DCP allows a concave term (e.g. ``sigma_max(A) - sigma_min(A)``).
    """
    A = cp.Expression.cast_to_const(A)
    check_square_stack(A, "sigma_min")
    if anchor is None:
        anchor = Anchor(shape=A.shape, expr=A)
    elif not isinstance(anchor, Anchor):
        anchor = Anchor(shape=A.shape, value=anchor, expr=A)
    else:
        anchor.bind(A)
    return SigmaMin(A, anchor)
