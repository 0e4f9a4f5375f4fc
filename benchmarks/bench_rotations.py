"""Rotation averaging benchmark (paper §6.3, Figures 10–11): the issue's "Must show" numbers.

1. Discrete geodesics vs ``scipy.spatial.transform.Slerp`` over random pairs (angles up to
   170°, n = 2..16): max angle error, re-anchoring solves, time per geodesic.
2. Batched geodesics: one joint convex problem vs a loop of single ones.
3. Karcher means vs an independent Riemannian gradient-descent mean (scipy log/exp), vs the
   exact minimiser of the discrete chain energy (same gradient descent on Σ w sin²(d/2n)),
   and the chordal ``Rotation.mean``, for n_links = 1..8 at several spreads.
4. Time of a Karcher mean of 4 rotations (paper: 2 s in MATLAB+YALMIP+MOSEK), paper mode
   (n_links=5) and exact mode (n_links=None) on Clarabel and SCS, direct assembly of the anchored
   rows vs CVXPY's compile per solve vs Parameter anchors; an 8-segment geodesic.
5. The Figure 11 grid: border deviation of ours vs Alexa's log-exp grid, and what the grid
   costs with the paper's initialisation per cell, with warm starts, and with one compiled
   DPP problem reused for every cell (a hand-written loop on singval's Rewriter/session —
   ``singval.solve`` cannot reuse a compilation across calls).

Writes ``results/bench_rotations.md`` and ``results/bench_rotations.csv``.

    python benchmarks/bench_rotations.py              # full run (~2 min on 2 cores)
    python benchmarks/bench_rotations.py --quick      # smoke run
"""

from __future__ import annotations

import argparse
import csv
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

warnings.filterwarnings("ignore", message="The problem has an expression with dimension greater than 2")

import cvxpy as cp  # noqa: E402
from scipy.spatial.transform import Rotation, Slerp  # noqa: E402

import singval as sv  # noqa: E402
from singval.apps import rotations as rot  # noqa: E402
from singval.apps.rotations._base import _chain_operator  # noqa: E402
from singval.rotations import geodesic_angle, project_to_rotations  # noqa: E402

ROWS: list[dict] = []


def record(section: str, metric: str, value: float, **keys) -> None:
    ROWS.append(dict(section=section, metric=metric, value=float(value), **{k: v for k, v in keys.items()}))


def deg(x) -> float:
    return float(np.degrees(np.max(x)))


def slerp(Ga, Gb, t):
    return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([Ga, Gb])))(t).as_matrix()


def riemannian_mean(R, w, n_links=None, iters=5000):
    """Fixed-step Riemannian gradient descent on SO(3) (scipy log/exp); g = d² or 4n² sin²(d/2n)."""
    Rs = Rotation.from_matrix(R)
    w = np.asarray(w) / np.sum(w)
    M = Rotation.from_matrix(R).mean(weights=w)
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


def cluster(rng, k, spread_deg):
    """k rotations at angles in [spread/2, spread] from a random centre (so within a ball of radius spread)."""
    centre = Rotation.random(random_state=rng)
    axes = rng.standard_normal((k, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    ang = np.radians(spread_deg) * rng.uniform(0.5, 1.0, (k, 1))
    return (centre * Rotation.from_rotvec(ang * axes)).as_matrix()


# ----------------------------------------------------------------------------------------- 1
def bench_geodesics(rng, pairs: int, ns) -> list[str]:
    lines = ["## 1. Discrete geodesic vs scipy Slerp",
             (f"{pairs} random pairs per n (random Ga, angle uniform in [1°, 170°], random axis); one solve per "
             "pair (`batch='loop'`), Clarabel, default loop options (`step_tol=1e-6`)."), "",
             ("| n | pairs | max angle error (°) | at angle (°) | solves median / max | time per geodesic (s) | "
             "max \\|σ−1\\| before projection |"),
             "|---|---|---|---|---|---|---|"]
    all_err = []
    for n in ns:
        errs, iters, times, angs, orth = [], [], [], [], []
        for _ in range(pairs):
            Ga = Rotation.random(random_state=rng).as_matrix()
            axis = rng.standard_normal(3)
            ang = rng.uniform(1.0, 170.0)
            Gb = Ga @ Rotation.from_rotvec(np.radians(ang) * axis / np.linalg.norm(axis)).as_matrix()
            sol = rot.geodesic(Ga, Gb, n, batch="loop", return_result=True)
            err = deg(geodesic_angle(sol.path, slerp(Ga, Gb, np.arange(n + 1) / n)))
            errs.append(err)
            iters.append(sol.iterations)
            times.append(sol.time)
            angs.append(ang)
            orth.append(sol.orthogonality_error)
        i = int(np.argmax(errs))
        all_err += errs
        record("geodesic", "max_err_deg", max(errs), n=n, solver="CLARABEL")
        record("geodesic", "median_iters", np.median(iters), n=n, solver="CLARABEL")
        record("geodesic", "mean_time_s", np.mean(times), n=n, solver="CLARABEL")
        lines.append(f"| {n} | {pairs} | {max(errs):.2e} | {angs[i]:.0f} | {int(np.median(iters))} / {max(iters)} | "
                     f"{np.mean(times):.3f} | {max(orth):.1e} |")
    lines += ["", f"Over all {len(all_err)} pairs: max error **{max(all_err):.2e}°** (target < 1e-4°).", ""]
    return lines


# ----------------------------------------------------------------------------------------- 2
def bench_batch(rng, reps: int) -> list[str]:
    lines = ["## 2. Batched geodesics: one joint problem vs a loop", "",
             "| pairs B | n | joint s | loop s | joint solves | loop solves (sum) | max \\|joint − loop\\| |",
             "|---|---|---|---|---|---|---|"]
    for B, n in ((4, 5), (16, 5), (8, 12), (32, 8)):
        Ga = Rotation.random(B, random_state=rng).as_matrix()
        Gb = Rotation.random(B, random_state=rng).as_matrix()
        tj, tl = [], []
        for _ in range(reps):
            j = rot.geodesic(Ga, Gb, n, batch="joint", return_result=True)
            lp = rot.geodesic(Ga, Gb, n, batch="loop", return_result=True)
            tj.append(j.time)
            tl.append(lp.time)
        record("batch", "joint_s", min(tj), n=n, case=f"B={B}")
        record("batch", "loop_s", min(tl), n=n, case=f"B={B}")
        lines.append(f"| {B} | {n} | {min(tj):.3f} | {min(tl):.3f} | {j.iterations} | {lp.iterations} | "
                     f"{np.abs(j.path - lp.path).max():.1e} |")
    lines.append("")
    return lines


# ----------------------------------------------------------------------------------------- 3
def bench_karcher(rng, sets: int, spreads, links) -> list[str]:
    lines = ["## 3. Karcher mean vs the Riemannian mean and scipy's chordal mean",
             (f"{sets} random sets of 4 rotations per spread (each at {{spread/2 … spread}} from a random centre), "
             "random weights; Clarabel. Errors are the max over the sets, in degrees. 'vs discrete' is the "
             "distance to the exact minimiser of the discrete energy Σ w_j sin²(d_j/2n) (by gradient descent), i.e. "
             "the accuracy of the solve itself; 'vs Riemannian' includes the O(1/n²) discretisation."), "",
             ("| spread (°) | n_links | vs Riemannian (°) | vs discrete (°) | Rotation.mean vs Riemannian (°) | "
             "main solves (median) | all solves (median) | time (s, median) |"),
             "|---|---|---|---|---|---|---|---|"]
    for spread in spreads:
        data = []
        for _ in range(sets):
            R = cluster(rng, 4, spread)
            w = rng.uniform(0.2, 1.0, 4)
            w /= w.sum()
            data.append((R, w, riemannian_mean(R, w), Rotation.from_matrix(R).mean(weights=w).as_matrix()))
        chordal = max(deg(geodesic_angle(c, ref)) for _, _, ref, c in data)
        for n in links:
            e_r, e_d, it, itall, tm = [], [], [], [], []
            for R, w, ref, _ in data:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    sol = rot.karcher_mean(R, w, n_links=n, return_result=True)
                e_r.append(deg(geodesic_angle(sol.mean, ref)))
                e_d.append(deg(geodesic_angle(sol.mean, riemannian_mean(R, w, n_links=n))))
                it.append(sol.iterations)
                itall.append(sol.total_iterations)
                tm.append(sol.time)
            for metric, val in (("err_riemannian_deg", max(e_r)), ("err_discrete_deg", max(e_d)),
                                ("err_chordal_deg", chordal), ("median_time_s", np.median(tm))):
                record("karcher", metric, val, n=n, spread_deg=spread, solver="CLARABEL")
            lines.append(f"| {spread:g} | {n} | {max(e_r):.2e} | {max(e_d):.1e} | {chordal:.2e} | "
                         f"{int(np.median(it))} | {int(np.median(itall))} | {np.median(tm):.3f} |")
    lines.append("")
    return lines


# ----------------------------------------------------------------------------------------- 4
def _timed(fn, reps: int):
    """``fn()`` ``reps`` times: the median run's result, median wall and CPU seconds."""
    out, walls, cpus = [], [], []
    for _ in range(reps):
        w0, c0 = time.perf_counter(), time.process_time()
        out.append(fn())
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    mid = int(np.argsort(walls)[len(walls) // 2])
    return out[mid], float(np.median(walls)), float(np.median(cpus))


def _compile_share(sol) -> tuple[float, float]:
    comp = solve_t = 0.0
    stages = sol.results.values() if isinstance(sol.results, dict) else [sol]
    for st in stages:
        runs = st.results if isinstance(st, rot.GeodesicSolution) else [st]
        for r in runs:
            tt = r.totals()
            comp += tt["compile_time"] + tt["rewrite_time"]
            solve_t += tt["solve_time"]
    return comp, solve_t


def _load() -> str:
    import os

    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def bench_timing(rng, reps: int, sets: int) -> list[str]:
    import singval.solvers.direct as direct

    load0 = _load()
    lines = ["## 4. Time of Karcher means of 4 rotations and of an 8-segment geodesic (paper: 2 s for the Karcher "
             "mean, MATLAB + YALMIP + MOSEK)",
             (f"Median of {reps} runs, wall and CPU (process) seconds; the paper's initialisation (centroid solve + "
             "4 geodesics) included in paper mode. 'anchored rows': `direct` = CVXPY compiles once per problem and "
             "singval appends the anchored σmin rows per solve (`singval.solvers.direct`, the default up to "
             f"{direct.DIRECT_MAX_ANCHORS} anchor matrices); `compile per solve` = the CVXPY path forced "
             "(`DIRECT_MAX_ANCHORS = 0`); `DPP parameter` = anchors as CVXPY Parameters (`anchor_mode='parameter'`, "
             "one DPP compile). Exact mode (`n_links=None`): levels 1, 2, … extrapolated in 1/n² to 1e-3°, "
             f"worst of {sets} random sets (4 rotations at {{spread/2 … spread}} from a random centre, random "
             "weights) against the Riemannian mean by gradient descent."), "",
             ("| problem | solver | anchored rows | time (s) | CPU (s) | solves | compile s | solve s | "
             "vs Riemannian (°) |"),
             "|---|---|---|---|---|---|---|---|---|"]
    R = cluster(rng, 4, 60.0)
    w = np.full(4, 0.25)
    ref = riemannian_mean(R, w)
    for solver in ("CLARABEL", "SCS"):  # warm-up: imports, solver probes
        rot.karcher_mean(R, n_links=2, solver=solver)

    def row(problem, solver, path, fn, err_of=None, n=5):
        saved = direct.DIRECT_MAX_ANCHORS
        direct.DIRECT_MAX_ANCHORS = 0 if path == "compile per solve" else saved
        try:
            sol, wall, cpu = _timed(fn, reps)
        finally:
            direct.DIRECT_MAX_ANCHORS = saved
        comp, solve_t = _compile_share(sol) if hasattr(sol, "results") else (float("nan"), float("nan"))
        err = "" if err_of is None else f"{err_of(sol):.2e}"
        solves = sol.total_iterations if hasattr(sol, "total_iterations") else sol.iterations
        record("timing", "median_time_s", wall, solver=solver, case=f"{problem}/{path}", n=n)
        record("timing", "median_cpu_s", cpu, solver=solver, case=f"{problem}/{path}", n=n)
        lines.append(f"| {problem} | {solver} | {path} | {wall:.3f} | {cpu:.3f} | {solves} | {comp:.3f} | "
                     f"{solve_t:.3f} | {err} |")

    def vs_ref(sol):
        return deg(geodesic_angle(sol.mean, ref))

    paper = "Karcher, paper (n_links=5), 60°"
    for solver, path, kw in (("CLARABEL", "direct", {}), ("CLARABEL", "compile per solve", {}),
                             ("CLARABEL", "DPP parameter", {"anchor_mode": "parameter"}), ("SCS", "direct", {}),
                             ("SCS", "compile per solve", {}), ("SCS (preset high)", "direct", {"preset": "high"})):
        name = solver.split()[0]
        row(paper, solver, path, lambda name=name, kw=kw: rot.karcher_mean(
            R, n_links=5, solver=name, return_result=True, **kw), vs_ref)
    for spread in (20.0, 45.0, 90.0):
        data = []
        for _ in range(sets):
            Rs = cluster(rng, 4, spread)
            ws = rng.uniform(0.2, 1.0, 4)
            ws /= ws.sum()
            data.append((Rs, ws, riemannian_mean(Rs, ws)))
        for path in ("direct", "compile per solve"):
            walls, cpus, errs, solves, levels = [], [], [], [], []
            saved = direct.DIRECT_MAX_ANCHORS
            direct.DIRECT_MAX_ANCHORS = 0 if path == "compile per solve" else saved
            try:
                for Rs, ws, rf in data:
                    with warnings.catch_warnings():  # a 90° spread can exceed the ball test (a warning only)
                        warnings.simplefilter("ignore", RuntimeWarning)
                        sol, wall, cpu = _timed(lambda Rs=Rs, ws=ws: rot.karcher_mean(Rs, ws, return_result=True),
                                                reps)
                    walls.append(wall)
                    cpus.append(cpu)
                    errs.append(deg(geodesic_angle(sol.mean, rf)))
                    solves.append(sol.total_iterations)
                    levels.append(sol.n_links)
            finally:
                direct.DIRECT_MAX_ANCHORS = saved
            problem = f"Karcher, exact (levels 1..{min(levels)}-{max(levels)}), {spread:g}°"
            record("timing", "max_time_s", max(walls), solver="CLARABEL", case=f"exact {spread:g}/{path}")
            record("timing", "err_riemannian_deg", max(errs), solver="CLARABEL", case=f"exact {spread:g}/{path}")
            lines.append(f"| {problem} | CLARABEL | {path} | {np.median(walls):.3f} (max {max(walls):.3f}) | "
                         f"{np.median(cpus):.3f} | {int(np.median(solves))} | | | {max(errs):.2e} |")
    Ga, Gb = Rotation.random(2, random_state=rng).as_matrix()
    for solver, path in (("CLARABEL", "direct"), ("CLARABEL", "compile per solve"), ("SCS", "direct")):
        row("geodesic, 8 segments", solver, path,
            lambda solver=solver: rot.geodesic(Ga, Gb, 8, solver=solver, return_result=True), n=8)
    lines += ["", f"Load average (1/5/15 min) at the start of this section: {load0}; at its end: {_load()} "
              "(2 cores; the machine was shared)."]
    lines.append("")
    return lines


# ----------------------------------------------------------------------------------------- 5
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="few pairs/sets (smoke run)")
    ap.add_argument("--pairs", type=int, default=12, help="random pairs per n")
    ap.add_argument("--sets", type=int, default=4, help="random rotation sets per spread")
    ap.add_argument("--reps", type=int, default=5, help="repetitions of the timing runs")
    ap.add_argument("--grid", type=int, nargs=2, default=(5, 5), help="explore grid shape")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "bench_rotations.md")
    ap.add_argument("--only-timing", action="store_true", help="section 4 only (written to --out)")
    args = ap.parse_args()
    if args.quick:
        args.pairs, args.sets, args.reps = 2, 1, 1
    rng = np.random.default_rng(2014)
    t0 = time.perf_counter()
    if args.only_timing:
        lines = bench_timing(rng, args.reps, args.sets)
    else:
        lines = bench_geodesics(rng, args.pairs, range(2, 17))
        lines += bench_batch(rng, 1 if args.quick else 2)
        lines += bench_karcher(rng, args.sets, (20.0, 45.0, 90.0), range(1, 9))
        lines += bench_timing(rng, args.reps, args.sets)
        lines += bench_explore(tuple(args.grid), 5)
    total = time.perf_counter() - t0
    import clarabel
    import scs
    head = ("# Rotations benchmark (paper §6.3)\n\n"
            "Command: `python benchmarks/bench_rotations.py"
            + ("" if len(sys.argv) == 1 else " " + " ".join(sys.argv[1:]))
            + "`\n\n"
            f"Machine: {platform.machine()}, {platform.system()}, Python {platform.python_version()}, "
            f"cvxpy {cp.__version__}, clarabel {clarabel.__version__}, scs {scs.__version__}; total {total:.0f} s.\n\n")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(head + "\n".join(lines) + "\n")
    keys = ["section", "metric", "value", "solver", "n", "spread_deg", "case"]
    with open(args.out.with_suffix(".csv"), "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=keys)
        wr.writeheader()
        for row in ROWS:
            wr.writerow({k: row.get(k, "") for k in keys})
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')} in {total:.0f} s")


if __name__ == "__main__":
    main()
