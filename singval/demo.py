"""``make demo``: project random 3×3 matrices onto singular-value bounds and certify the result.

Run with ``python -m singval.demo``.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from rich.console import Console
from rich.table import Table

import singval as sv


def main(seed: int = 0, m: int = 8, low: float = 0.5, high: float = 1.5) -> int:
    """Project ``m`` random matrices onto ``{low <= σ <= high, det > 0}``; print certified ranges."""
    console = Console(width=None if Console().is_terminal else 130)
    rng = np.random.default_rng(seed)
    targets = rng.standard_normal((m, 3, 3)) * 1.2
    X = cp.Variable((m, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - targets)),
                      [sv.sigma_max(X) <= high, sv.sigma_min(X) >= low])
    table = Table(title=f"{m} random 3×3 matrices projected onto {low} ≤ σ ≤ {high}, det > 0")
    for col in ("solver", "status", "iters", "objective", "σmin range", "σmax range", "flips", "certified", "time"):
        table.add_column(col)
    failed = False
    for solver in ("CLARABEL", "SCS"):
        for a in sv.problem_anchors(prob):
            a.value = np.broadcast_to(np.eye(3), a.shape).copy()  # same start for both solvers
        res = sv.solve(prob, solver=solver)
        cert = sv.certify(np.asarray(X.value), sigma_max=high, sigma_min=low, orientation=True, rtol=1e-4)
        failed |= not cert.ok
        table.add_row(solver, res.status, str(res.n_iterations), f"{res.objective:.6f}",
                      f"{cert.sigma_min.min():.6f} … {cert.sigma_min.max():.6f}",
                      f"{cert.sigma_max.min():.6f} … {cert.sigma_max.max():.6f}", str(cert.flips),
                      "[green]yes[/]" if cert.ok else "[red]NO[/]", f"{res.total_time:.2f} s")
    s = np.linalg.svd(targets, compute_uv=False)
    flipped = int(np.sum(np.linalg.det(targets) < 0))
    console.print(f"targets: σ in [{s.min():.3f}, {s.max():.3f}], {flipped} with det < 0")
    console.print(table)
    console.print("σ ranges are from numpy SVD of the returned matrices, independent of the solver.")
    return 3 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
