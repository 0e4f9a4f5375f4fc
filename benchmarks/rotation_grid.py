"""Section 5 of ``bench_rotations.py``: the Figure 11 grid, ours against Alexa's log-exp grid, and what the grid
costs with the paper's initialisation per cell, with warm starts, and with one compiled DPP problem reused for
every cell (:func:`reused_grid`, a hand-written loop on singval's Rewriter and backend session)."""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
from rotation_rows import deg, record
from scipy.spatial.transform import Rotation

import singval as sv
from singval.apps import rotations as rot
from singval.apps.rotations._base import _chain_operator
from singval.rotations import geodesic_angle, project_to_rotations


def reused_grid(C: np.ndarray, W: np.ndarray, n: int, step_tol: float = 1e-6, max_iters: int = 100):
    """Every cell of the grid from ONE compiled DPP problem: weights and anchors are Parameters.

    Benchmark-only: drives singval's Rewriter and backend session directly (``singval.solve``
    rebuilds its Rewriter, hence recompiles, on every call). Cells are warm-started from the
    previous cell. Returns the grid and the total number of convex solves.
    """
    from singval.lowering import Rewriter
    from singval.solvers import get_backend, preset_options

    k = 4
    nvar = 1 + k * (n - 1)
    X = cp.Variable((nvar, 3, 3))
    wpar = cp.Parameter(k, nonneg=True, value=np.full(k, 0.25))
    anchor = sv.Anchor(shape=(nvar, 3, 3), expr=X)
    xf = cp.reshape(X, (9 * nvar,), order="C")
    terms = []
    for j in range(k):
        nodes = [[C[j]] + [1 + j * (n - 1) + i for i in range(n - 1)] + [0]]
        D, c = _chain_operator(nodes, nvar, np.array([np.sqrt(n)]))
        terms.append(wpar[j] * cp.sum_squares(D @ xf + c))
    prob = cp.Problem(cp.Minimize(cp.sum(cp.hstack(terms))), [sv.sigma_min(X, anchor=anchor) >= 1])
    rw = Rewriter(prob, anchor_mode="parameter")
    session = get_backend("CLARABEL").session(rw, preset_options("CLARABEL", "default"))
    rows, cols = W.shape[:2]
    grid = np.empty((rows, cols, 3, 3))
    corner = {(0, 0): 0, (0, cols - 1): 1, (rows - 1, 0): 2, (rows - 1, cols - 1): 3}
    # start: chains from the centre cell's linear interpolants towards the chordal mean
    m0 = project_to_rotations(C.mean(0))
    t = (np.arange(1, n) / n)[:, None, None]
    start = np.concatenate([m0[None]] + [project_to_rotations((1 - t) * C[j] + t * m0) for j in range(k)])
    solves = 0
    cur = start
    for r in range(rows):
        for c in range(cols):
            if (r, c) in corner:
                grid[r, c] = C[corner[(r, c)]]
                continue
            wpar.value = np.maximum(W[r, c], 1e-9)  # zero weights leave chains undetermined
            anchor.value = project_to_rotations(cur)
            prev = cur
            for _ in range(max_iters):
                session.solve()
                solves += 1
                val = np.asarray(X.value)
                step = np.linalg.norm(val - prev, axis=(1, 2)).max()
                anchor.value = project_to_rotations(val)
                prev = val
                if step <= step_tol:
                    break
            cur = project_to_rotations(prev)
            grid[r, c] = cur[0]
    return grid, solves


def bench_explore(shape, n: int) -> list[str]:
    C = Rotation.from_euler("xyz", [[0, 0, 0], [0, 0, 80], [70, 0, 0], [60, 10, 70]], degrees=True).as_matrix()
    Cg = Rotation.from_euler("xyz", [[20, -30, 10], [10, 40, 80], [80, 0, -30], [60, 50, 70]], degrees=True).as_matrix()
    lines = ["## 5. Figure 11: the exploration grid, ours vs Alexa (2002)",
             (f"{shape[0]}×{shape[1]} grid, n_links = {n}, Clarabel. Corner sets: A = Euler xyz (0,0,0), (0,0,80), "
             "(70,0,0), (60,10,70)° (top-left is the identity); B = (20,-30,10), (10,40,80), (80,0,-30), "
             "(60,50,70)° (no identity corner). 'to curve' = angle from each border entry to the closest point "
             "of the geodesic arc between its corners (0 = on the geodesic); 'to SLERP(u)' = angle to SLERP at "
             "the entry's own parameter u = c/(cols−1) (ours: the n_links discretisation moves the point along "
             "the geodesic, O(1/n²))."), "",
             "| corners | border | ours to curve (°) | ours to SLERP(u) (°) | Alexa to curve (°) "
             "| Alexa to SLERP(u) (°) |",
             "|---|---|---|---|---|---|"]
    for label, corners in (("A", C), ("B", Cg)):
        res = rot.explore(corners, shape, n_links=n, return_result=True)
        for b in ("top", "bottom", "left", "right"):
            o, a = res.border_ours[b], res.border_alexa[b]
            lines.append(f"| {label} | {b} | {o.curve_deg:.1e} | {o.slerp_deg:.3f} | {a.curve_deg:.3f} | "
                         f"{a.slerp_deg:.3f} |")
            record("explore", "ours_curve_deg", o.curve_deg, case=f"{label}/{b}", n=n)
            record("explore", "alexa_curve_deg", a.curve_deg, case=f"{label}/{b}", n=n)
            record("explore", "ours_slerp_deg", o.slerp_deg, case=f"{label}/{b}", n=n)
            record("explore", "alexa_slerp_deg", a.slerp_deg, case=f"{label}/{b}", n=n)
        inner = deg(geodesic_angle(res.ours[1:-1, 1:-1], res.alexa[1:-1, 1:-1]))
        lines.append(f"| {label} | interior: max ours vs Alexa | {inner:.3f} | | | |")
    lines += ["", "Cost of the grid (corners A):", "",
              "| strategy | time (s) | convex solves | max deviation from the paper-init grid (°) |",
              "|---|---|---|---|"]
    t0 = time.perf_counter()
    paper = rot.explore(C, shape, n_links=n, warm_start=False, return_result=True)
    t_paper = time.perf_counter() - t0
    t0 = time.perf_counter()
    warm = rot.explore(C, shape, n_links=n, warm_start=True, return_result=True)
    t_warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid, solves = reused_grid(C, rot.bilinear_weights(shape), n)
    t_reuse = time.perf_counter() - t0
    def tot(r):
        return sum(s.total_iterations for s in r.solutions)
    for name, t, sol, g in (("paper init per cell (`warm_start=False`)", t_paper, tot(paper), paper.ours),
                            ("warm start from the neighbour (`explore` default)", t_warm, tot(warm), warm.ours),
                            ("one compiled DPP problem, weights + anchors as Parameters (hand loop)", t_reuse, solves,
                             grid)):
        dev = deg(geodesic_angle(g, paper.ours))
        lines.append(f"| {name} | {t:.2f} | {sol} | {dev:.1e} |")
        record("explore_cost", "time_s", t, case=name, n=n)
    lines.append("")
    return lines
