"""What ``sigma_max`` and ``sigma_min`` share: one value per matrix of a ``(d, d)`` or ``(m, d, d)`` argument."""

from __future__ import annotations

from typing import ClassVar

import cvxpy as cp
from cvxpy.atoms.atom import Atom

from singval.errors import ShapeError

__all__ = ["MatrixStackAtom", "check_square_stack"]


def check_square_stack(expr: cp.Expression, atom: str) -> None:
    """Raise :class:`ShapeError` unless ``expr`` has shape ``(d, d)`` or ``(m, d, d)``."""
    shape = tuple(expr.shape)
    if len(shape) not in (2, 3) or shape[-1] != shape[-2] or shape[-1] == 0:
        raise ShapeError(
            f"{atom} needs a square matrix expression of shape (d, d) or a stack (m, d, d); got shape {shape}."
        )


class MatrixStackAtom(Atom):
    """An atom of shape ``()`` for a ``(d, d)`` argument and ``(m,)`` for a stack ``(m, d, d)``, with the
    curvature and sign its subclass declares, monotone in no direction, and no gradient (singval rewrites
    the atoms into LMIs; nothing differentiates them)."""

    #: True for a convex atom, False for a concave one
    CONVEX: ClassVar[bool]
    #: the sign CVXPY may assume, (nonnegative, nonpositive)
    SIGN: ClassVar[tuple[bool, bool]]

    def shape_from_args(self) -> tuple[int, ...]:
        return tuple(self.args[0].shape[:-2])

    def sign_from_args(self) -> tuple[bool, bool]:
        return self.SIGN

    def is_atom_convex(self) -> bool:
        return self.CONVEX

    def is_atom_concave(self) -> bool:
        return not self.CONVEX

    def is_incr(self, idx: int) -> bool:
        return False

    def is_decr(self, idx: int) -> bool:
        return False

    def _grad(self, values: list[object]) -> list[None]:
        return [None]
