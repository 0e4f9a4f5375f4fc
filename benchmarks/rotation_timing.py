"""Section 4 of ``bench_rotations.py``: the time of a Karcher mean of 4 rotations (paper: 2 s in
MATLAB + YALMIP + MOSEK), paper and exact mode, Clarabel and SCS, the three ways of adding the anchored rows;
and of an 8-segment geodesic. Also run alone: ``python benchmarks/bench_rotations.py --only-timing``."""

from __future__ import annotations

import time
import warnings

import numpy as np
from rotation_rows import cluster, deg, record, riemannian_mean
from scipy.spatial.transform import Rotation

from singval.apps import rotations as rot
from singval.rotations import geodesic_angle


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
