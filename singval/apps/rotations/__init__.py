"""Averaging rotations (paper §6.3): discrete geodesics, weighted Karcher means, the Figure 11 grid.

Nothing here computes a log or an exp of a rotation (that is the paper's point);
only the comparison method :func:`alexa_grid` (Alexa 2002) and the diagnostics do.

* :func:`geodesic` — eq. (21): ``min n Σ_i ||R_{i+1} − R_i||_F²`` over the inner
  matrices ``R_1..R_{n−1}`` with ``σmin(R_i) ≥ 1`` (anchored, re-anchored by
  :func:`singval.solve`), ``R_0 = Ga``, ``R_n = Gb``, started from the linear
  interpolant. Its minimiser is SLERP at ``t_i = i/n``.
* :func:`karcher_mean` — eq. (22): ``k`` such chains ``R^j → R`` sharing their
  free end ``R``; ``Σ_j w_j f(Υ^j)`` minimised over all inner matrices and ``R``.
  For a chain of ``n`` equal steps along a geodesic of angle ``d``,
  ``f = 8 n² sin²(d / 2n)``, so the discrete mean minimises ``Σ_j w_j sin²(d_j / 2n)``:
  the chordal (``Rotation.mean``) mean for ``n = 1``, the Riemannian (Karcher) mean as
  ``n → ∞`` (error ``O(1/n²)``).
* :func:`explore` — Figure 11: bilinearly weighted Karcher means of four corner
  rotations on a grid, next to Alexa's ``exp(Σ w_i log R_i)``, with how far each
  grid's border strays from the exact geodesics between the corners.

Inputs are ``(…, 3, 3)`` arrays or :class:`scipy.spatial.transform.Rotation` objects;
when a :class:`~scipy.spatial.transform.Rotation` goes in, one comes out.
"""


from singval.apps.rotations._base import ROTATION_ATOL, discrete_energy
from singval.apps.rotations.explore import (
    BorderDeviation,
    ExploreResult,
    alexa_grid,
    alexa_mean,
    bilinear_weights,
    border_deviation,
    explore,
)
from singval.apps.rotations.geodesic import GeodesicSolution, geodesic
from singval.apps.rotations.karcher import KarcherSolution, enclosing_radius, karcher_mean

__all__ = [
    "ROTATION_ATOL",
    "BorderDeviation",
    "ExploreResult",
    "GeodesicSolution",
    "KarcherSolution",
    "alexa_grid",
    "alexa_mean",
    "bilinear_weights",
    "border_deviation",
    "discrete_energy",
    "enclosing_radius",
    "explore",
    "geodesic",
    "karcher_mean",
]
