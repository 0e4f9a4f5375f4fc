"""Karcher means to a tolerance: discrete means at 1, 2, 3, … links, Richardson-extrapolated in 1/n².

The mean of chains of ``n`` links minimises ``Σ_j w_j sin²(d_j / 2n)``; expanding ``sin²`` shows it is a
smooth function of ``h = 1/n²`` whose value at ``h = 0`` is the Riemannian (Karcher) mean. Polynomial
extrapolation to ``h = 0`` through the levels ``n = 1..L`` (the entries of the 3×3 matrices, then the
polar rotation: no log or exp) removes one power of ``h`` per level. Measured on the exact discrete means
(4 rotations, random weights, worst of 6 sets), error in degrees:

==========  ==========  ==========  ==========  ==========
spread      n = 5 only  levels 1-3  levels 1-4  levels 1-5
==========  ==========  ==========  ==========  ==========
20°         2.6e-3      6.5e-7      6.8e-10     3e-13
45°         3.0e-2      2.2e-4      1.1e-6      3.2e-9
90°         2.5e-1      4.6e-2      9.1e-4      8.7e-6
==========  ==========  ==========  ==========  ==========

while refining alone would need ``n ≈ 70`` links for 1e-3° at 90° (error ∝ 1/n²): extrapolation wins by
far (docs/architecture.md decision 27). Levels are added until the extrapolated mean moves by less than
``tol_deg``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from singval.apps.rotations._base import Array, _chain_problem, _solve
from singval.rotations import geodesic_angle, project_to_rotations

__all__ = ["ExactLevels", "refine_mean", "extrapolation_weights", "MAX_LEVELS"]

#: Most levels (links) tried before giving up on ``tol_deg`` (with a RuntimeWarning).
MAX_LEVELS = 12


def extrapolation_weights(levels: list[int]) -> Array:
    """Weights ``L_i`` with ``Σ_i L_i f(1/n_i²)`` the value at 0 of the polynomial through the levels.

    Parameters
    ----------
    levels : list of int
        Link counts ``n_i`` (distinct, >= 1).

    Returns
    -------
    ndarray, shape (len(levels),)
        Lagrange weights at ``h = 0`` for the nodes ``h_i = 1/n_i²``; they sum to 1.
    """
    h = 1.0 / np.asarray(levels, dtype=float) ** 2
    out = np.ones(h.size)
    for i in range(h.size):
        for k in range(h.size):
            if k != i:
                out[i] *= -h[k] / (h[i] - h[k])
    return out


@dataclass
class ExactLevels:
    """What :func:`refine_mean` computed.

    Attributes
    ----------
    mean : ndarray, shape (3, 3)
        The extrapolated mean.
    levels : list of int
        Link counts solved, ``1, 2, …, n``.
    level_means : ndarray, shape (len(levels), 3, 3)
        The discrete mean of each level.
    chains : ndarray, shape (k, n+1, 3, 3)
        The finest level's chains (their free end is that level's discrete mean).
    change_deg : float
        How far (degrees) the extrapolated mean moved with the last level.
    results : dict
        ``"centroid"`` (level 1), ``"level2"`` … and ``"main"`` (the finest level): :class:`~singval.Result`.
    """

    mean: Array
    levels: list[int]
    level_means: Array
    chains: Array
    change_deg: float
    results: dict[str, Any] = field(default_factory=dict)


def _resample(chains: Array, n: int) -> Array:
    """Chains (k, m+1, 3, 3) resampled at ``n + 1`` evenly spaced parameters (linear blend, then polar)."""
    m = chains.shape[1] - 1
    t = np.arange(n + 1) * m / n
    i = np.minimum(np.floor(t).astype(int), m - 1)
    frac = (t - i)[None, :, None, None]
    return project_to_rotations((1 - frac) * chains[:, i] + frac * chains[:, i + 1])


def _level(Ra: Array, wa: Array, n: int, start: Array, name: str, opts: dict, what: str) -> tuple[Array, Any]:
    """Solve (22) with ``n`` links from ``start`` chains (k, n+1, 3, 3); the solved chains and the Result."""
    ka = Ra.shape[0]
    if n == 1:
        nodes = [[Ra[j], 0] for j in range(ka)]
        prob, X = _chain_problem(nodes, 1, np.sqrt(wa), start[:1, -1])
    else:
        nodes = [[Ra[j]] + [1 + j * (n - 1) + i for i in range(n - 1)] + [0] for j in range(ka)]
        init = np.concatenate([start[:1, -1], start[:, 1:-1].reshape(-1, 3, 3)])
        prob, X = _chain_problem(nodes, 1 + ka * (n - 1), np.sqrt(n * wa), init)
    res = _solve(prob, name, opts, what)
    Xv = project_to_rotations(np.asarray(X.value))
    chains = np.empty((ka, n + 1, 3, 3))
    chains[:, 0] = Ra
    chains[:, -1] = Xv[0]
    if n > 1:
        chains[:, 1:-1] = Xv[1:].reshape(ka, n - 1, 3, 3)
    return chains, res


def refine_mean(Ra: Array, wa: Array, mean0: Array, name: str, opts: dict, tol_deg: float,
                max_levels: int = MAX_LEVELS) -> ExactLevels:
    """Discrete means at ``n = 1, 2, …`` links, extrapolated in ``1/n²`` until the mean moves < ``tol_deg``.

    Parameters
    ----------
    Ra : ndarray, shape (k, 3, 3)
        Rotations of positive weight (k >= 2).
    wa : ndarray, shape (k,)
        Their weights (sum 1).
    mean0 : ndarray, shape (3, 3)
        Start of the level-1 (chordal) solve, e.g. the Euclidean centroid.
    name, opts : str, dict
        Solver and loop options for :func:`singval.solve`.
    tol_deg : float
        Stop when the extrapolated mean moves by less than this (degrees).
    max_levels : int
        Most levels; reaching it without meeting ``tol_deg`` warns.

    Returns
    -------
    ExactLevels
    """
    results: dict[str, Any] = {}
    levels: list[int] = []
    means: list[Array] = []
    chains = np.stack([Ra, np.broadcast_to(mean0, Ra.shape)], axis=1)
    extrapolated = None
    change = np.inf
    for n in range(1, max_levels + 1):
        start = chains if n == 1 else _resample(chains, n)
        if n > 2:  # predict this level's mean from the expansion m_n ≈ E + c/n² (fewer re-anchoring solves)
            prev = n - 1
            start[:, -1] = project_to_rotations(extrapolated + (chains[0, -1] - extrapolated) * prev**2 / n**2)
        elif n == 2:
            start[:, -1] = chains[0, -1]  # one shared free end
        chains, res = _level(Ra, wa, n, start, name, opts, f"karcher_mean (exact, {n} links)")
        results["centroid" if n == 1 else f"level{n}"] = res
        levels.append(n)
        means.append(chains[0, -1])
        L = extrapolation_weights(levels)
        new = project_to_rotations(np.tensordot(L, np.asarray(means), axes=1))
        if extrapolated is not None:
            change = float(np.degrees(geodesic_angle(new, extrapolated)))
        extrapolated = new
        if change < tol_deg:
            break
    else:
        warnings.warn(f"karcher_mean: the extrapolated mean still moved by {change:.3g}° after {max_levels} levels "
                      f"(tol_deg {tol_deg:g}); returning the last extrapolation.", RuntimeWarning, stacklevel=4)
    results["main"] = results.pop(f"level{levels[-1]}")  # levels[-1] >= 2: the first change is at level 2
    assert extrapolated is not None
    return ExactLevels(mean=extrapolated, levels=levels, level_means=np.asarray(means), chains=chains,
                       change_deg=change, results=results)
