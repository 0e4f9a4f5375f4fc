"""Certification by plain numpy SVD: σ ranges, distortion, flips and bound violations."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from singval.display import facts_html, facts_repr
from singval.errors import BoundError, ShapeError

__all__ = ["Certificate", "certify", "singular_values"]


def singular_values(A: ArrayLike) -> NDArray[np.float64]:
    """Singular values of a stack, descending.

    Parameters
    ----------
    A : array_like, shape (m, d, d) or (d, d)

    Returns
    -------
    ndarray, shape (m, d)
    """
    A = np.asarray(A, dtype=float)
    if A.ndim == 2:
        A = A[None]
    if A.ndim != 3 or A.shape[-1] != A.shape[-2]:
        raise ShapeError(f"certify needs matrices of shape (m, d, d) or (d, d); got {A.shape}.")
    if not np.all(np.isfinite(A)):
        bad = int(np.flatnonzero(~np.isfinite(A).all(axis=(1, 2)))[0])
        raise ShapeError(f"certify: matrix {bad} contains NaN or inf.")
    return np.linalg.svd(A, compute_uv=False)


@dataclass
class Certificate:
    """Facts about a stack of matrices, computed by ``numpy.linalg.svd``.

    Attributes
    ----------
    sigma_max, sigma_min, det, distortion : ndarray, shape (m,)
        Per matrix. ``distortion = σmax / σmin`` (inf where σmin = 0).
    flips : int
        Matrices with ``det < 0``.
    bounds : dict
        The bounds checked (name -> value).
    violations : dict
        Bound name -> worst relative violation (0 when met), e.g. ``σmax/Γ - 1``.
    rtol : float
        Relative tolerance: a bound counts as met when its violation ``<= rtol``.
    """

    sigma_max: NDArray[np.float64]
    sigma_min: NDArray[np.float64]
    det: NDArray[np.float64]
    distortion: NDArray[np.float64]
    flips: int
    bounds: dict[str, float] = field(default_factory=dict)
    violations: dict[str, float] = field(default_factory=dict)
    rtol: float = 1e-4

    @property
    def worst_violation(self) -> float:
        """Largest relative violation over all checked bounds (0 if none is broken)."""
        return max(self.violations.values(), default=0.0)

    @property
    def ok(self) -> bool:
        """All bounds met within ``rtol`` and, when orientation was required, no flips."""
        return self.worst_violation <= self.rtol and ("orientation" not in self.bounds or self.flips == 0)

    def summary(self) -> dict[str, Any]:
        """Scalars only (JSON-ready)."""
        return {
            "max_sigma_max": float(self.sigma_max.max()),
            "min_sigma_min": float(self.sigma_min.min()),
            "max_distortion": float(self.distortion.max()),
            "flips": int(self.flips),
            "bounds": dict(self.bounds),
            "violations": dict(self.violations),
            "worst_violation": float(self.worst_violation),
            "rtol": float(self.rtol),
            "ok": bool(self.ok),
        }

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter."""
        m = int(np.size(self.sigma_max))
        return {
            "ok": self.ok, "matrices": m,
            "sigma_range": f"[{self.sigma_min.min():.6g}, {self.sigma_max.max():.6g}]" if m else None,
            "max_distortion": float(self.distortion.max()) if m else None, "flips": self.flips,
            "bounds": self.bounds or None, "worst_violation": self.worst_violation, "rtol": self.rtol,
        }

    def __repr__(self) -> str:
        return facts_repr("Certificate", self.facts())

    def _repr_html_(self) -> str:
        return facts_html("singval.Certificate", self.facts())

    def to_dict(self) -> dict[str, Any]:
        """Everything, arrays as lists."""
        d = asdict(self)
        for k in ("sigma_max", "sigma_min", "det", "distortion"):
            d[k] = np.asarray(d[k]).tolist()
        return d


def certify(
    A: ArrayLike,
    *,
    sigma_max: float | ArrayLike | None = None,
    sigma_min: float | ArrayLike | None = None,
    distortion: float | None = None,
    orientation: bool = False,
    rtol: float = 1e-4,
) -> Certificate:
    """Certify a stack of matrices against singular-value bounds.

    Parameters
    ----------
    A : array_like, shape (m, d, d) or (d, d)
        Numeric matrices (e.g. differentials from final vertex positions).
    sigma_max : float or array (m,), optional
        Require ``σmax(A_j) <= sigma_max``.
    sigma_min : float or array (m,), optional
        Require ``σmin(A_j) >= sigma_min``.
    distortion : float, optional
        Require ``σmax/σmin <= distortion`` (conformal distortion, bcd).
    orientation : bool
        Require ``det A_j > 0`` (no flips).
    rtol : float
        Relative tolerance on every bound.

    Returns
    -------
    Certificate
    """
    s = singular_values(A)
    A = np.asarray(A, dtype=float).reshape(-1, s.shape[1], s.shape[1])
    smax, smin = s[:, 0], s[:, -1]
    det = np.linalg.det(A)
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.where(smin > 0, smax / np.where(smin > 0, smin, 1.0), np.inf)
    bounds: dict[str, float] = {}
    viol: dict[str, float] = {}

    def _check(name: str, bound: Any, values: np.ndarray, upper: bool) -> None:
        b = np.asarray(bound, dtype=float)
        if not np.all(np.isfinite(b)) or np.any(b < 0):
            raise BoundError(f"certify: bound {name} must be finite and nonnegative; got {bound}.")
        bounds[name] = float(np.max(b)) if upper else float(np.min(b))
        with np.errstate(divide="ignore", invalid="ignore"):
            if upper:
                rel = np.where(b > 0, values / np.where(b > 0, b, 1.0) - 1.0, np.where(values > 0, np.inf, 0.0))
            else:
                rel = np.where(b > 0, 1.0 - values / np.where(b > 0, b, 1.0), 0.0)
        viol[name] = float(max(0.0, np.max(rel)))

    if sigma_max is not None:
        _check("sigma_max", sigma_max, smax, upper=True)
    if sigma_min is not None:
        _check("sigma_min", sigma_min, smin, upper=False)
    if distortion is not None:
        if distortion < 1:
            raise BoundError(f"certify: a distortion bound is at least 1; got {distortion}.")
        _check("distortion", distortion, dist, upper=True)
    flips = int(np.sum(det < 0))
    if orientation:
        bounds["orientation"] = 1.0
    return Certificate(sigma_max=smax, sigma_min=smin, det=det, distortion=dist, flips=flips,
                       bounds=bounds, violations=viol, rtol=rtol)
