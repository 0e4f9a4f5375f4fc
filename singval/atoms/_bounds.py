"""Checks of constant bounds written against singval atoms (``sigma_max(A) <= Γ``)."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from singval.errors import BoundError


def check_bound(other: object, atom_name: str, relation: str) -> None:
    """Raise :class:`BoundError` when a constant bound is NaN/inf or negative.

    Expressions that are not constants (variables, parameters without a value,
    ``k * sigma_min(A)``) are left to the solve-time checks.
    """
    value: object
    if isinstance(other, cp.Expression):
        if not other.is_constant() or other.parameters():
            return
        value = other.value
    else:
        value = other
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return
    if not np.all(np.isfinite(arr)):
        raise BoundError(f"{atom_name}(A) {relation} bound: the bound contains NaN or inf.")
    if np.any(arr < 0):
        raise BoundError(
            f"{atom_name}(A) {relation} bound: the bound must be nonnegative (singular values are >= 0); "
            f"got min {arr.min():g}."
        )
