"""Independent references for rotations, with scipy only (no singval): Slerp between two rotations, a Karcher
mean by Riemannian gradient descent, and random clusters of rotations. Shared by the rotation tests and
``benchmarks/bench_rotations.py`` (one reference, so a benchmark figure and a test measure the same thing)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def slerp(Ga: np.ndarray, Gb: np.ndarray, t) -> np.ndarray:
    """scipy's Slerp from ``Ga`` to ``Gb`` (3, 3) at the parameters ``t`` (k,): shape (k, 3, 3)."""
    return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([Ga, Gb])))(t).as_matrix()


def riemannian_mean(R: np.ndarray, w=None, n_links: int | None = None, iters: int = 5000) -> np.ndarray:
    """Fixed-step Riemannian gradient descent on SO(3) with scipy's log/exp, from the chordal mean.

    Minimises Σ_j w_j g(d_j) over M, d_j = |log(Mᵀ R_j)|, with g(d) = d² (the Karcher mean) or,
    for ``n_links = n``, g(d) = 4 n² sin²(d / 2n) (what the discrete chains of length n measure).
    The Riemannian gradient is -Σ_j w_j g'(d_j)/(2 d_j) log(Mᵀ R_j). ``R`` (k, 3, 3), ``w`` (k,) (default
    equal); returns M (3, 3).
    """
    Rs = Rotation.from_matrix(R)
    w = np.full(len(R), 1.0 / len(R)) if w is None else np.asarray(w) / np.sum(w)
    M = Rs.mean(weights=w)
    for _ in range(iters):
        v = (M.inv() * Rs).as_rotvec()
        d = np.linalg.norm(v, axis=1)
        c = np.ones_like(d) if n_links is None else np.where(
            d > 1e-12, n_links * np.sin(d / n_links) / np.maximum(d, 1e-300), 1.0)
        step = (w * c) @ v / (w * c).sum()
        M = M * Rotation.from_rotvec(step)
        if np.linalg.norm(step) < 1e-15:
            break
    return M.as_matrix()


def cluster(rng: np.random.Generator, k: int, spread_deg: float) -> np.ndarray:
    """k rotations (k, 3, 3) at angles in [spread/2, spread] from a random centre (so within a ball of radius
    spread), about random axes."""
    centre = Rotation.random(random_state=rng)
    axes = rng.standard_normal((k, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    ang = np.radians(spread_deg) * rng.uniform(0.5, 1.0, (k, 1))
    return (centre * Rotation.from_rotvec(ang * axes)).as_matrix()
