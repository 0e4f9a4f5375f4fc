"""Colour ranges chosen from the data and the bound: one rule for every render and figure writer and for
``singval view`` / ``sv.show`` (:func:`field_color_range` gives a cell field's range by its name)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["BOUND_SLACK", "FIELD_FLOORS", "LOWER_BOUNDED", "color_range", "bound_annotation", "field_color_range"]

#: the range is stretched up to the bound when the bound is at most this factor above the data's maximum, so a
#: map that nearly reaches its bound shows the bound at the top of the colour bar; a bound far above the data
#: (e.g. ICP's k_max = 5 on distortions of 1-1.5) leaves the range to the data, so the variation stays visible
BOUND_SLACK = 1.25

#: the lower end of a cell field's range where it has one by definition: a distortion is >= 1
FIELD_FLOORS = {"distortion": 1.0, "isometric_distortion": 1.0}

#: cell fields whose certified bound is a lower bound (``sigma_min >= gamma``; ``det >= 0`` for orientation)
LOWER_BOUNDED = frozenset({"sigma_min", "det"})


def _finite(values: ArrayLike | Iterable[ArrayLike]) -> np.ndarray:
    if isinstance(values, np.ndarray):
        arrays = [values]
    elif isinstance(values, list | tuple) and values and not np.isscalar(values[0]):
        arrays = [np.asarray(v, dtype=float).ravel() for v in values if v is not None]
    else:
        arrays = [np.asarray(values, dtype=float)]
    flat = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays]) if arrays else np.zeros(0)
    return flat[np.isfinite(flat)]


def color_range(values: ArrayLike | Iterable[ArrayLike], bound: float | None = None, *,
                floor: float | None = None, lower: bool = False) -> tuple[float, float]:
    """The colour range ``(lo, hi)`` for per-element values and an optional upper bound.

    ``hi`` is the data's maximum, raised to ``bound`` when the bound lies within :data:`BOUND_SLACK` of it
    (a bound far above the data would squeeze the colours into one end); ``lo`` is ``floor`` (e.g. 1 for a
    distortion), or the data's minimum. Every finite value lies in ``[lo, hi]`` unless it is below ``floor``.
    With ``lower=True`` the bound is a lower one and the rule is mirrored: ``lo`` is lowered to the bound when
    it lies below ``lo`` by at most ``(BOUND_SLACK - 1) * |lo|``; ``hi`` is the data's maximum.

    Parameters
    ----------
    values : array_like, shape (m,), or a sequence of such arrays
        Values to colour (NaN and inf are ignored).
    bound : float, optional
        The bound the values are held to (marked by :func:`bound_annotation`).
    floor : float, optional
        Fixed lower end.
    lower : bool
        ``bound`` is a lower bound (``sigma_min``, ``det``).

    Returns
    -------
    (float, float)
        ``lo < hi``.
    """
    v = _finite(values)
    if v.size == 0:
        lo = 0.0 if floor is None else float(floor)
        hi = float(bound) if bound is not None and bound > lo else lo + 1.0
        return lo, hi
    lo = float(v.min()) if floor is None else float(floor)
    hi = float(v.max())
    if bound is not None and np.isfinite(bound):
        if not lower and hi <= bound <= BOUND_SLACK * max(hi, 1e-300):
            hi = float(bound)
        elif lower and lo - (BOUND_SLACK - 1.0) * max(abs(lo), 1e-300) <= bound <= lo:
            lo = float(bound)
    if hi <= lo:
        hi = lo + max(abs(lo), 1.0) * 1e-6
    return lo, hi


def field_color_range(name: str, values: ArrayLike | Iterable[ArrayLike],
                      bound: float | None = None) -> tuple[float, float]:
    """The colour range of the cell field ``name``: :func:`color_range` with the field's floor
    (:data:`FIELD_FLOORS`) and the bound's side (:data:`LOWER_BOUNDED`). Used by the run pictures and by
    ``singval view`` / ``sv.show``, so the two show a run on the same range.

    Parameters
    ----------
    name : str
        ``distortion``, ``isometric_distortion``, ``sigma_max``, ``sigma_min``, ``det``, ...
    values : array_like, shape (m,), or a sequence of such arrays
    bound : float, optional
        The field's certified bound.

    Returns
    -------
    (float, float)
        ``lo < hi``.
    """
    return color_range(values, bound, floor=FIELD_FLOORS.get(name), lower=name in LOWER_BOUNDED)


def bound_annotation(bound: float | None, clim: tuple[float, float], label: str = "bound") -> dict[float, str]:
    """Annotations for a pyvista colour bar marking ``bound`` when it lies in ``clim`` (else none).

    Parameters
    ----------
    bound : float, optional
    clim : (float, float)
    label : str

    Returns
    -------
    dict of float to str
        ``{bound: "bound 2"}`` or ``{}``.
    """
    if bound is None or not np.isfinite(bound) or not clim[0] <= bound <= clim[1]:
        return {}
    return {float(bound): f"{label} {bound:.3g}"}
