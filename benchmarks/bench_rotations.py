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

Sections 4 and 5 are ``rotation_timing.py`` and ``rotation_grid.py``; the recorded rows that every section
uses are ``rotation_rows.py``, the references the tests' (``tests/rotation_refs.py``). Writes
``results/bench_rotations.md`` and ``results/bench_rotations.csv``.

    python benchmarks/bench_rotations.py              # full run (~2 min on 2 cores)
    python benchmarks/bench_rotations.py --quick      # smoke run
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

warnings.filterwarnings("ignore", message="The problem has an expression with dimension greater than 2")

import cvxpy as cp  # noqa: E402
from csvrows import write_rows  # noqa: E402
from rotation_grid import bench_explore, reused_grid  # noqa: E402,F401
from rotation_rows import ROWS, cluster, deg, record, riemannian_mean, slerp  # noqa: E402,F401
from rotation_timing import bench_timing  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from singval.apps import rotations as rot  # noqa: E402
from singval.rotations import geodesic_angle  # noqa: E402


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
    write_rows(args.out.with_suffix(".csv"), ROWS, keys)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')} in {total:.0f} s")


if __name__ == "__main__":
    main()
