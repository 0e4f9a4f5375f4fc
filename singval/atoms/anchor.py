"""The anchor rotation(s) of a ``sigma_min`` term (paper §4.2: the convex piece R·C_γ)."""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import ArrayLike

from singval.errors import ParameterValueError, ShapeError
from singval.rotations import is_rotation

__all__ = ["Anchor"]


class Anchor(cp.Parameter):
    """Rotation(s) ``R`` that select the convex subset ``R·C_γ`` of ``{σmin ≥ γ, det ≥ 0}``.

    An ``Anchor`` is a CVXPY :class:`~cvxpy.Parameter` of shape ``(d, d)`` or
    ``(m, d, d)`` whose value must be rotation(s). It remembers the expression it
    anchors (:attr:`expr`) so that the re-anchoring loop can set it to the polar
    rotation of that expression's value after each solve. It may be used in
    ordinary CVXPY expressions too (e.g. the ARAP energy ``||A - R||²``).

    Parameters
    ----------
    shape : tuple of int, optional
        ``(d, d)`` or ``(m, d, d)``. Taken from ``value`` or ``expr`` when omitted.
    value : array_like, shape (d, d) or (m, d, d), optional
        Initial rotation(s); identity when omitted.
    expr : cvxpy.Expression, optional
        The expression (same shape) whose polar rotation this anchor tracks.
    name : str, optional
    """

    def __init__(
        self,
        shape: tuple[int, ...] | None = None,
        value: ArrayLike | None = None,
        expr: cp.Expression | None = None,
        name: str | None = None,
    ) -> None:
        if shape is None:
            if value is not None:
                shape = np.shape(value)
            elif expr is not None:
                shape = expr.shape
            else:
                raise ShapeError("Anchor needs a shape, a value or an expression to take its shape from.")
        shape = tuple(int(s) for s in shape)
        if len(shape) not in (2, 3) or shape[-1] != shape[-2]:
            raise ShapeError(f"An Anchor has shape (d, d) or (m, d, d); got {shape}.")
        if expr is not None and tuple(expr.shape) != shape:
            raise ShapeError(f"Anchor of shape {shape} cannot anchor an expression of shape {expr.shape}.")
        super().__init__(shape, name=name)
        self._expr: cp.Expression | None = expr
        if value is None:
            value = np.broadcast_to(np.eye(shape[-1]), shape).copy()
        self.value = value

    @property
    def dim(self) -> int:
        """The matrix size d."""
        return self.shape[-1]

    @property
    def expr(self) -> cp.Expression | None:
        """The expression whose polar rotation this anchor follows, or None."""
        return self._expr

    def bind(self, expr: cp.Expression) -> None:
        """Attach the anchor to ``expr`` (same shape). Rebinding to another expression is an error."""
        if tuple(expr.shape) != self.shape:
            raise ShapeError(f"Anchor {self.name()} of shape {self.shape} cannot anchor an expression of shape "
                             f"{expr.shape}.")
        if self._expr is not None and self._expr is not expr:
            raise ShapeError(
                f"Anchor {self.name()} already anchors another expression; create one Anchor per expression "
                "(two terms on the same expression object may share one)."
            )
        self._expr = expr

    def _validate_value(self, val: Any, sparse_path: bool = False) -> np.ndarray:
        if val is None:
            raise ParameterValueError(f"Anchor {self.name()} must hold rotation(s); got None.")
        val = np.asarray(val, dtype=float)
        if val.shape != self.shape:
            raise ShapeError(f"Anchor {self.name()} has shape {self.shape}; got a value of shape {val.shape}.")
        if not np.all(np.isfinite(val)):
            raise ParameterValueError(f"Anchor {self.name()}: value contains NaN or inf.")
        ok = is_rotation(val, atol=1e-6)
        if not np.all(ok):
            bad = np.flatnonzero(~np.atleast_1d(ok))
            raise ParameterValueError(
                f"Anchor {self.name()}: value is not a rotation (R^T R = I, det R = +1) at index {int(bad[0])} "
                f"({bad.size} bad in all); use singval.rotations.project_to_rotations first."
            )
        return np.asarray(val, dtype=float)

    def __repr__(self) -> str:
        return f"Anchor(shape={self.shape}, name={self.name()!r})"
