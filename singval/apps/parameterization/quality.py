"""Rest-mesh quality of the parameterisation (``benchmarks/start_maps.py`` reports it per model).

The cube layout refines fTetWild's mesh (boundary edges split where the cube's edges cross them, flat
simplices split), and the splits leave slivers: measured on bunny-s (2,340 fTetWild tets, 4,631 after the
layout), the smallest quality went from 0.166 to 0.0004, with 288 tets below 0.1 (none before); 131 of
those have 3 of their 4 vertices on the boundary, 102 two, and smoothing the interior vertices did not
help (tried: 5-20 steps of Laplacian smoothing that never lowers a tet's quality left 279 below 0.1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["tet_quality"]

_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def tet_quality(V: NDArray[np.float64], T: NDArray[np.int64]) -> NDArray[np.float64]:
    """``6√2 |t| / ℓ³`` per tet, ``ℓ`` the root-mean-square edge length: 1 for a regular tet, <= 0 if flipped.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    T : ndarray, shape (m, 4)

    Returns
    -------
    ndarray, shape (m,)
    """
    P = V[T]
    vol = np.linalg.det(P[:, 1:] - P[:, :1]) / 6.0
    ell2 = np.mean([np.sum((P[:, i] - P[:, j]) ** 2, axis=1) for i, j in _PAIRS], axis=0)
    return 6.0 * np.sqrt(2.0) * vol / np.maximum(ell2, 1e-300) ** 1.5
