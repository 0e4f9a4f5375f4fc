"""The :class:`Mesh` container: vertex positions and simplicial elements."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from singval.mesh._arrays import as_elements, as_vertices

__all__ = ["Mesh"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in the plane (``d = 2``) or a tet mesh (``d = 3``).

    The arrays are copied and made read-only. Unpacks as ``V, T = mesh``.
    Only shapes and index ranges are checked here; use
    :func:`singval.mesh.validate` for the geometric checks.

    Attributes
    ----------
    vertices : ndarray, shape (n, d), float64
    elements : ndarray, shape (m, d + 1), int64
    """

    vertices: np.ndarray
    elements: np.ndarray

    def __post_init__(self) -> None:
        V = np.array(as_vertices(self.vertices, name="vertices"), dtype=np.float64, copy=True)
        T = np.array(as_elements(self.elements, n_cols=V.shape[1] + 1, n_vertices=len(V),
                                 name="elements"), dtype=np.int64, copy=True)
        V.setflags(write=False)
        T.setflags(write=False)
        object.__setattr__(self, "vertices", V)
        object.__setattr__(self, "elements", T)

    @property
    def dim(self) -> int:
        """Spatial dimension ``d`` (2 or 3)."""
        return int(self.vertices.shape[1])

    @property
    def n_vertices(self) -> int:
        """Number of vertices ``n``."""
        return int(self.vertices.shape[0])

    @property
    def n_elements(self) -> int:
        """Number of elements ``m``."""
        return int(self.elements.shape[0])

    @property
    def simplex_kind(self) -> str:
        """``"triangle"`` (d = 2) or ``"tet"`` (d = 3)."""
        return "triangle" if self.dim == 2 else "tet"

    def __iter__(self) -> Iterator[np.ndarray]:
        yield self.vertices
        yield self.elements

    def __repr__(self) -> str:
        return (f"Mesh({self.n_vertices} vertices, {self.n_elements} {self.simplex_kind}s, "
                f"d={self.dim})")
