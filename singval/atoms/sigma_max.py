"""``sigma_max``: the largest singular value of one matrix or of each matrix in a stack."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from singval.atoms._bounds import check_bound
from singval.atoms._stack import MatrixStackAtom, check_square_stack
from singval.memo import singular_values

__all__ = ["SigmaMax", "sigma_max", "check_square_stack"]


class SigmaMax(MatrixStackAtom):
    """Largest singular value, convex. Shape ``()`` for ``(d, d)`` input, ``(m,)`` for ``(m, d, d)``.

    Singval's solve rewrites it into the LMI ``[[t I, A], [Aᵀ, t I]] ⪰ 0``
    (one batched PSD constraint for a stack) with an epigraph variable ``t``.
    """

    CONVEX = True
    SIGN = (True, False)  # nonnegative

    def __init__(self, A: cp.Expression) -> None:
        super().__init__(A)

    def validate_arguments(self) -> None:
        check_square_stack(self.args[0], "sigma_max")
        super().validate_arguments()

    def numeric(self, values: list[np.ndarray]) -> np.ndarray:
        """σmax of the value, shape ``()`` or ``(m,)`` (numpy SVD, remembered by content: :mod:`singval.memo`).

        CVXPY evaluates the atom once per constraint and per ``value`` read, and the loop's bound check reads
        every constraint's violation after each step: a stack of m matrices was SVD'd four times per check.
        """
        out: np.ndarray = singular_values(values[0])[..., 0].copy()
        return out

    def __le__(self, other: object) -> cp.constraints.Inequality:
        check_bound(other, "sigma_max", "<=")
        out: cp.constraints.Inequality = super().__le__(other)
        return out


def sigma_max(A: cp.Expression) -> SigmaMax:
    """Largest singular value of ``A`` (convex).

    Parameters
    ----------
    A : cvxpy.Expression, shape (d, d) or (m, d, d)
        Affine in the variables for DCP use.

    Returns
    -------
    SigmaMax
        Expression of shape ``()`` or ``(m,)``. Use as ``sigma_max(A) <= Gamma``
        (number, array ``(m,)``, Parameter or Variable) or in objectives.
    """
    return SigmaMax(cp.Expression.cast_to_const(A))
