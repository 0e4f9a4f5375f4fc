"""Structural tags: what singval's energies and constraints *are*, for backends that exploit it.

A CVXPY expression or constraint built by :mod:`singval.energies` /
:mod:`singval.constraints` carries one of these descriptions (attribute
``_singval_structure``). Generic CVXPY backends ignore them; the
structure-exploiting ADMM backend reads them instead of parsing expression
trees, and refuses anything untagged with a clear error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

if TYPE_CHECKING:
    from singval.maps import SimplicialMap

__all__ = ["QuadraticInX", "FixedEntries", "SingularValueBound", "tag", "structure_of"]

_ATTR = "_singval_structure"


@dataclass(eq=False)
class QuadraticInX:
    """``xᵀ H x + g()ᵀ x + c()`` in the map's unknowns ``x`` (n·d,).

    ``g`` and ``c`` are callables so they read the current anchors / parameter values.
    """

    x: cp.Variable
    H: sp.csr_matrix
    g: Callable[[], NDArray[np.float64]] | None = None
    c: Callable[[], float] | None = None
    name: str = "quadratic"

    def linear(self) -> NDArray[np.float64]:
        """Current linear coefficient, shape (n·d,)."""
        return np.zeros(self.x.size) if self.g is None else np.asarray(self.g(), dtype=float)

    def constant(self) -> float:
        """Current constant."""
        return 0.0 if self.c is None else float(self.c())


@dataclass(eq=False)
class FixedEntries:
    """``x[cols] == values()`` (handles, or single coordinates held on a face)."""

    x: cp.Variable
    cols: NDArray[np.int64]
    values: Callable[[], NDArray[np.float64]]


@dataclass(eq=False)
class SingularValueBound:
    """One of the paper's constraints on a map: ``kind`` in ``bi``, ``bsi``, ``bcd``, ``eqc``.

    ``k`` is a number or a CVXPY Parameter; ``scale`` is bsi's global scale
    variable, ``tau`` eqc's slack variable.
    """

    kind: str
    fmap: SimplicialMap
    k: Any
    scale: cp.Variable | None = None
    tau: cp.Variable | None = None
    extra: dict = field(default_factory=dict)

    def k_value(self) -> float:
        """Current value of ``k``."""
        return float(np.asarray(self.k.value if isinstance(self.k, cp.Expression) else self.k))


def tag(obj, info):
    """Attach ``info`` to a CVXPY expression or constraint and return the object."""
    setattr(obj, _ATTR, info)
    return obj


def structure_of(obj) -> Any | None:
    """The tag of ``obj``, or None."""
    return getattr(obj, _ATTR, None)
