"""The bound families' scalars in SINGVAL_ADMM: ``(t1, t2)`` as a linear function of a few variables ``θ``.

bcd: ``t1 = t, t2 = t/k`` per element (θ = t, shape (m,)); bi: constants ``k, (1 + margin)²/k`` (θ = None);
bsi: ``t1 = k s, t2 = s/k`` with one global ``s`` (θ = s, a float); eqc: ``t1 = k t2 + τ`` (θ = (t2, τ)).
The θ-update of the ADMM is the least-squares fit of ``(t1, t2)`` to given values, in closed form.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import NDArray

from singval.atoms.sigma_min import anchored_minorant
from singval.memo import remembered, singular_values
from singval.solvers.admm.svals import svals_det

__all__ = ["Theta", "anchored_feasible", "bound_violation", "bsi_loop_scale", "initial_theta", "scalars",
           "theta_update"]

Array = NDArray[np.float64]

#: θ of each kind: bcd an array (m,), bi None, bsi a float, eqc a pair (t2 (m,), τ)
Theta = Array | float | tuple[Array, float] | None


def scalars(kind: str, theta: Theta, k: float, m: int, margin: float) -> tuple[Array, Array]:
    """``(t1, t2)``, each of shape (m,), from θ for the (working) bound ``k``."""
    if kind == "bcd":
        t = cast(Array, theta)
        return t, t / k
    if kind == "bi":
        return np.full(m, k), np.full(m, (1.0 + margin) ** 2 / k)
    if kind == "bsi":
        s = cast(float, theta)
        return np.full(m, k * s), np.full(m, s / k)
    t2, tau = cast(tuple[Array, float], theta)
    return k * t2 + tau, t2


def theta_update(kind: str, v1: Array, v2: Array, k: float, w: Array, rho: float, c: float) -> Theta:
    """θ minimising ``Σ_j w_j ((t1_j - v1_j)² + (t2_j - v2_j)²)`` (eqc: plus ``c τ`` at penalty ``ρ``).

    Parameters
    ----------
    v1, v2 : ndarray, shape (m,)
    w : ndarray, shape (m,)
        The norm's weights (volumes).
    c : float
        eqc's coefficient of ``τ`` in the objective.
    """
    if kind == "bcd":
        return (v1 + v2 / k) / (1.0 + 1.0 / k**2)
    if kind == "bi":
        return None
    if kind == "bsi":
        return max(float(np.sum(w * (k * v1 + v2 / k)) / np.sum(w * (k**2 + 1.0 / k**2))), 0.0)
    tau = float(np.sum(w * (v1 - k * v2)) / np.sum(w) - c * (k**2 + 1) / (rho * np.sum(w)))
    t2 = (k * (v1 - tau) + v2) / (k**2 + 1)
    return (t2, tau)


def initial_theta(kind: str, s: Array, k: float) -> Theta:
    """θ at a map with singular values ``s`` (m, d), descending: scalars it meets (the tightest, but for bcd).

    bcd: per element the geometric mean of the ends of ``[σmax, k σmin]`` (σmax where that is empty), not
    σmax, the tight end it used to be: from there the θ-update kept the σmax copy at its bound, and 40 % of the
    elements of the 8k bar went through the projection's eigen-decomposition on every iteration, none being at
    the bound at the solution. At 60k tets (twisted bar, quiet machine): the same ADMM iteration counts, 38.7 ->
    24.3 ms per iteration, 87 -> 63 s in all, the objective 1.75e-5 relative higher.
    """
    if kind == "bcd":
        # t1 = θ, t2 = θ/k: any θ in [σmax, k σmin] is met; the geometric mean of the ends leaves both copies strictly
        # inside for an element below the bound, so its projections are the identity (the kernels' fast path)
        return np.maximum(s[:, 0], np.sqrt(s[:, 0] * k * np.maximum(s[:, -1], 0.0)))
    if kind == "bi":
        return None
    if kind == "bsi":
        return float(np.sqrt(max(s[:, 0].max() * max(s[:, -1].min(), 1e-12), 1e-12)))
    t2 = s[:, -1].copy()
    return (t2, float(np.max(s[:, 0] - k * t2)))


def bound_violation(kind: str, A: Array, k: float) -> float:
    """Largest relative violation of the bound ``k`` (the user's, untightened) by the differentials ``A``.

    ``A`` of shape (m, d, d); a flipped element is an infinite violation; eqc has no bound to violate.
    """
    if kind == "eqc":
        return 0.0
    s, det = svals_det(kind, A)  # numpy's answer; the numba pass from 20k 3×3 elements (svals.py)
    if np.any(det <= 0):
        return np.inf
    if kind == "bcd":
        return float(np.max(s[:, 0] / s[:, -1]) / k - 1.0)
    if kind == "bi":
        return float(max(s[:, 0].max() / k - 1.0, 1.0 - s[:, -1].min() * k))
    # bsi is certified with the best global scale s* = sqrt(max σmax · min σmin) (as the apps do)
    return float(np.sqrt(s[:, 0].max() / max(s[:, -1].min(), 1e-300)) / k - 1.0)


def anchored_feasible(kind: str, A: Array, R: Array, k: float, margin: float) -> bool:
    """Whether differentials ``A`` meet one solve's convex constraints for the working bound ``k``.

    The constraints of a solve are ``σmax(A_j) <= t1_j`` and ``λmin(sym(R_jᵀ A_j)) >= t2_j`` with the
    scalars of :func:`scalars` (bcd: ``t1 = θ_j``, ``t2 = θ_j / k``; bsi: ``k s`` and ``s / k``; bi: ``k`` and
    ``(1 + margin)² / k``); this says whether some θ makes ``A`` feasible. ``λmin(sym(Rᵀ A)) > 0`` with ``R`` a
    rotation implies ``det A > 0``, so a feasible map has no flipped element.

    Parameters
    ----------
    kind : {"bcd", "bsi", "bi"}
    A, R : ndarray, shape (m, d, d)
        Differentials and anchors (rotations).
    k : float
        The working bound.
    margin : float
        The solver's margin (bi's lower end).
    """
    lam = remembered("minorant", anchored_minorant, A, R)  # the key SigmaMin.numeric reads this map's under
    if not np.all(lam > 0):
        return False
    smax = singular_values(A)[:, 0]  # remembered: the loop's bound check of this map reads it again
    if kind == "bcd":
        return bool(np.all(smax <= k * lam))
    if kind == "bsi":
        return bool(smax.max() <= k * k * lam.min())
    if kind == "bi":
        return bool(smax.max() <= k and lam.min() >= (1.0 + margin) ** 2 / k)
    return False


def bsi_loop_scale(smax: Array, smin: Array, k: float) -> float:
    """bsi's global scale ``s`` with the least violation as the loop judges a map (each entry of
    ``σmax_j <= k s`` and ``σmin_j >= s / k`` against its element's σmax, ``iterate.points.breaks_bounds``).

    Minimises ``max(1 - k s / max_j σmax_j, max_j (s / k - σmin_j) / σmax_j)`` by bisection: the first term
    falls with ``s``, the second rises. ``smax``, ``smin`` of shape (m,).
    """
    top = float(smax.max())
    lo, hi = 0.0, k * top
    for _ in range(60):
        s = 0.5 * (lo + hi)
        if 1.0 - k * s / top > float(np.max((s / k - smin) / smax)):
            lo = s
        else:
            hi = s
    return 0.5 * (lo + hi)
