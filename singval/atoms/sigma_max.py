"""``sigma_max``: the largest singular value of one matrix or of each matrix in a stack."""

from __future__ import annotations

import hashlib

import cvxpy as cp
import numpy as np

from singval.atoms._bounds import check_bound
from singval.atoms._stack import MatrixStackAtom, check_square_stack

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
        """σmax of the value, shape ``()`` or ``(m,)``; the last one is remembered by content.

        CVXPY evaluates the atom once per constraint and per ``value`` read, and the loop's bound check reads
        every constraint's violation after each step: a stack of m matrices was SVD'd four times per check.
        """
        A = np.ascontiguousarray(values[0], dtype=float)
        key = (A.shape, hashlib.blake2b(A.tobytes(), digest_size=16).digest())
        memo: tuple[object, np.ndarray] | None = getattr(self, "_numeric_memo", None)
        if memo is not None and memo[0] == key:
            return memo[1].copy()
        out: np.ndarray = np.linalg.svd(A, compute_uv=False)[..., 0]
        self._numeric_memo = (key, out)
        return out.copy()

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
