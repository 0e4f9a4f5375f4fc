"""SCS's σ-bound violation against the scale of the map, without and with the first-order margin.

The clipped-SVD problem of ``tests/iterate/test_first_order.py`` scaled by ``c``: targets ``c T``, bounds
``0.5 c <= σ <= 1.5 c``, objective divided by ``c² m`` (SCS sees the same numbers). Prints, per ``c``, the worst
violation by numpy SVD over a few seeds. Used for ``benchmarks/results/compare_bars_full.md`` (margin section).

    python benchmarks/margin_scale.py [--seeds 3] [--m 40]
"""

from __future__ import annotations

import argparse

import cvxpy as cp
import numpy as np
from scipy.spatial.transform import Rotation

import singval as sv
from singval.solvers.cvxpy_backend import CvxpyBackend


def problem(c: float, m: int, seed: int) -> tuple[cp.Problem, cp.Variable]:
    """The scaled clipped-SVD problem and its variable (m, 3, 3)."""
    rng = np.random.default_rng(seed)
    axes = rng.standard_normal((m, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R = Rotation.from_rotvec(np.radians(rng.uniform(20, 120, m))[:, None] * axes).as_matrix()
    T = c * (R @ np.stack([np.diag(rng.choice([0.2, 0.35, 1.0, 2.0, 3.0], 3, replace=False)) for _ in range(m)]))
    X = cp.Variable((m, 3, 3))
    anchor = sv.Anchor(value=sv.project_to_rotations(T), expr=X)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T) / (c * c * m)),
                      [sv.sigma_max(X) <= 1.5 * c, sv.sigma_min(X, anchor=anchor) >= 0.5 * c])
    return prob, X


def worst_violation(c: float, m: int, seeds: int) -> float:
    """Largest ``max(σmax − 1.5c, 0.5c − σmin)`` over the seeds after an SCS solve at its default preset."""
    out = []
    for seed in range(seeds):
        prob, X = problem(c, m, seed)
        sv.solve(prob, solver="SCS")
        s = np.linalg.svd(X.value, compute_uv=False)
        out.append(max(s.max() - 1.5 * c, 0.5 * c - s.min()))
    return max(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--m", type=int, default=40)
    args = ap.parse_args()
    real = CvxpyBackend.bound_margin
    print("| c | no margin: worst violation | relative to c | with the margin: worst violation |")
    print("|---|---|---|---|")
    for c in (0.01, 0.1, 1.0, 10.0, 100.0):
        CvxpyBackend.bound_margin = lambda self, options: 0.0  # type: ignore[method-assign]
        bare = worst_violation(c, args.m, args.seeds)
        CvxpyBackend.bound_margin = real  # type: ignore[method-assign]
        with_margin = worst_violation(c, args.m, args.seeds)
        print(f"| {c:g} | {bare:+.2e} | {bare / c:+.2e} | {with_margin:+.2e} |", flush=True)


if __name__ == "__main__":
    main()
