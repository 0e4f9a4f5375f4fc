"""Core benchmark: a bcd-constrained ARAP deformation of tet bars, CVXPY path vs hand-assembled floor.

Each outer iteration re-anchors every rotation (both the ARAP frames and the σmin anchors), so the
anchors change every iteration and both LMIs are active (bcd with C = 2 on a hard bend, the
Figure 2 setup scaled to the bar). For every size and solver it records, per outer iteration:
rewrite/assembly, compile, solver set-up, solve, solver iterations and wall time, for

* ``cvxpy``: ``singval.solve`` (rewrite with constant anchors → CVXPY compile → solver), and
* ``direct``: the same problem assembled with scipy.sparse and passed to ``scs.SCS`` /
  ``clarabel.DefaultSolver`` (``benchmarks/direct.py``), the floor,

plus peak memory (each size runs in its own process). Writes ``results/bench_core.csv`` and
``results/bench_core.md``.

    python benchmarks/bench_core.py                    # 2k, 8k, 30k, 60k tets; SCS; Clarabel up to 8k
    python benchmarks/bench_core.py --sizes 2k --iters 2
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from csvrows import md_row, read_rows, write_results  # noqa: E402
from workers import last_json, worker_parser  # noqa: E402

#: vertex grids (nx, ny, nz) giving about the named number of tets (6 per grid cube)
SIZES = {"2k": (22, 5, 5), "8k": (38, 7, 7), "30k": (60, 10, 10), "60k": (83, 12, 12)}


def bend_targets(V: np.ndarray):
    """Figure 2's handles scaled to the bar: x-min slice fixed, x-max slice swung and pulled back."""
    lo, hi = V.min(0), V.max(0)
    fixed = np.flatnonzero(V[:, 0] <= lo[0] + 0.5)
    moved = np.flatnonzero(V[:, 0] >= hi[0] - 0.5)
    a, b = np.radians(70), np.radians(45)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    M = Rx @ Ry
    c = np.floor((hi + 1) / 2)
    shift = hi * np.array([-0.5, 0.0, -0.5])
    idx = np.concatenate([fixed, moved])
    tgt = np.concatenate([V[fixed], (V[moved] - c) @ M + c + shift])
    return idx, tgt


def aaap_init(fmap, idx, tgt):
    """Unconstrained AAAP with the handles: one sparse solve (the paper's initialisation)."""
    import scipy.sparse.linalg as spla

    H = fmap.aaap_hessian + 1e-12 * __import__("scipy.sparse", fromlist=["eye"]).eye(fmap.n * 3)
    cols = (idx[:, None] * 3 + np.arange(3)).ravel()
    free = np.setdiff1d(np.arange(fmap.n * 3), cols)
    x = np.zeros(fmap.n * 3)
    x[cols] = tgt.ravel()
    rhs = -H[free][:, cols] @ x[cols]
    x[free] = spla.spsolve(H[free][:, free].tocsc(), rhs)
    return x.reshape(-1, 3)


def run_size(size: str, solver: str, iters: int, eps: float) -> list[dict]:
    warnings.filterwarnings("ignore")
    import cvxpy as cp
    from direct import DirectBcd, solve_clarabel, solve_scs

    import singval as sv
    from singval.constraints import bcd, positions
    from singval.energies import arap
    from singval.maps import SimplicialMap
    from singval.mesh import bar

    mesh = bar(*SIZES[size])
    V, T = mesh.vertices, mesh.elements
    idx, tgt = bend_targets(V)
    C = 2.0
    rows = []
    opts = {"SCS": {"eps_abs": eps, "eps_rel": eps, "max_iters": 100_000},
            "CLARABEL": {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8},
            "SINGVAL_ADMM": {}}[solver]
    # Untimed start: AAAP, then (if its frames are infeasible for bcd) phase-I and one solve, so
    # both timed paths start from the same feasible anchors.
    warm = SimplicialMap(V, T, U0=aaap_init(SimplicialMap(V, T), idx, tgt))
    wprob = cp.Problem(cp.Minimize(arap(warm)), bcd(warm, C) + positions(warm, idx, tgt))
    start = sv.solve(wprob, solver="SINGVAL_ADMM", max_iters=2, phase1="auto")
    U0 = warm.U

    # ---- CVXPY path
    fmap = SimplicialMap(V, T, U0=U0)
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, C) + positions(fmap, idx, tgt))
    t0 = time.perf_counter()
    res = sv.solve(prob, solver=solver, max_iters=iters, tol=0.0, phase1="auto", solver_options=opts)
    total = time.perf_counter() - t0
    for r in res.main_iterations:
        rows.append(dict(size=size, m=fmap.m, solver=solver, path="cvxpy", iteration=r.index,
                         rewrite=r.rewrite_time, compile=r.compile_time, setup=r.setup_time or 0.0,
                         solve=r.solve_time, solver_iters=r.solver_iterations, reanchor=r.reanchor_time,
                         wall=r.rewrite_time + r.compile_time + r.solve_time + r.reanchor_time,
                         objective=r.objective, status=r.status))
    cert = sv.certify(fmap.differentials(), distortion=C, orientation=True)
    rows[-1]["max_distortion"] = float(cert.distortion.max())
    rows[-1]["total"] = total
    rows[-1]["start_phase1"] = start.phase1_slack is not None

    if solver == "SINGVAL_ADMM":  # no hand-assembled twin: the backend is its own direct path
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        for r in rows:
            r["peak_rss_gib"] = peak
        return rows

    # ---- direct path
    direct = DirectBcd(fmap.D, fmap.volumes, 3, (idx[:, None] * 3 + np.arange(3)).ravel(), tgt, C)
    R = sv.project_to_rotations((fmap.D @ U0.ravel()).reshape(-1, 3, 3))
    kind = "scs" if solver == "SCS" else "clarabel"
    warm = None
    t_all = time.perf_counter()
    for it in range(iters):
        scale = float(2 * fmap.m) if solver == "SCS" else 1.0  # singval's SCS objective scale (one per cone pair)
        P, q, A, b, cones, t_build = direct.data(R, kind, objective_scale=scale)
        if solver == "SCS":
            sol, t_setup, t_solve, n_it, status = solve_scs(P, q, A, b, cones, opts, warm)
            warm = sol
        else:
            sol, t_setup, t_solve, n_it, status = solve_clarabel(P, q, A, b, cones, opts)
        t1 = time.perf_counter()
        x = direct.x_of(np.asarray(sol["x"]))
        obj = float(x @ (direct.H @ x) - 2 * (direct.D.T @ (direct.w * R.ravel())) @ x + 3 * fmap.volumes.sum())
        R = sv.project_to_rotations((direct.D @ x).reshape(-1, 3, 3))
        t_re = time.perf_counter() - t1
        rows.append(dict(size=size, m=fmap.m, solver=solver, path="direct", iteration=it, rewrite=t_build,
                         compile=0.0, setup=t_setup, solve=t_setup + t_solve, solver_iters=n_it, reanchor=t_re,
                         wall=t_build + t_setup + t_solve + t_re, objective=obj, status=status))
    rows[-1]["total"] = time.perf_counter() - t_all
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # KiB -> GiB
    for r in rows:
        r["peak_rss_gib"] = peak
    return rows


def summarise(rows: list[dict]) -> str:
    lines = ["| tets | solver | path | rewrite/assemble s | compile s | solver set-up s | solve s | solver iters | "
             "wall s / iter | wall ratio vs direct | s per solver iter | objective (iter 1) | peak RSS GiB |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    keys = sorted({(r["m"], r["solver"]) for r in rows})
    for m, solver in keys:
        per = {}
        for path in ("cvxpy", "direct"):
            sel = [r for r in rows if r["m"] == m and r["solver"] == solver and r["path"] == path]
            if sel:
                per[path] = sel
        for path, sel in per.items():
            def mean(k, sel=sel):
                return float(np.mean([r[k] for r in sel]))
            wall = mean("wall")
            ratio = wall / float(np.mean([r["wall"] for r in per["direct"]])) if "direct" in per else float("nan")
            iters = max(1, np.sum([r["solver_iters"] for r in sel]))
            sit = float(np.sum([r["solve"] - r["setup"] for r in sel]) / iters)
            lines.append(md_row(m, solver, path, *(f"{mean(k):.2f}" for k in ("rewrite", "compile", "setup", "solve")),
                                f"{mean('solver_iters'):.0f}", f"{wall:.2f}", f"{ratio:.2f}", f"{sit * 1e3:.1f} ms",
                                f"{sel[0]['objective']:.6f}", f"{sel[0]['peak_rss_gib']:.2f}"))
    return "\n".join(lines)


def main() -> None:
    ap = worker_parser(__doc__, "bench_core")
    ap.add_argument("--sizes", default="2k,8k,30k,60k")
    ap.add_argument("--solvers", default="SCS,CLARABEL,SINGVAL_ADMM")
    ap.add_argument("--clarabel-max", type=int, default=8000, help="largest tet count run with Clarabel")
    ap.add_argument("--iters", type=int, default=3, help="outer (re-anchoring) iterations per run")
    ap.add_argument("--eps", type=float, default=1e-4, help="SCS eps_abs = eps_rel")
    ap.add_argument("--timeout", type=float, default=None, help="seconds per (size, solver) worker")
    ap.add_argument("--append", action="store_true", help="keep the other rows of an earlier run in --out")
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(run_size(args.worker[0], args.worker[1], args.iters, args.eps)))
        return
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = read_rows(out.with_suffix(".csv"), missing_ok=True) if args.append else []
    failed: list[str] = []
    for size in args.sizes.split(","):
        for solver in args.solvers.split(","):
            nx, ny, nz = SIZES[size]
            if solver == "CLARABEL" and 6 * (nx - 1) * (ny - 1) * (nz - 1) > args.clarabel_max:
                continue
            print(f"[bench_core] {size} {solver} ...", file=sys.stderr, flush=True)
            try:
                done = subprocess.run([sys.executable, __file__, "--worker", size, solver, "--iters", str(args.iters),
                                       "--eps", str(args.eps)], capture_output=True, text=True, check=True,
                                      timeout=args.timeout)
            except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
                failed.append(f"{size} {solver}: {type(exc).__name__}")
                print(f"    failed: {exc}", file=sys.stderr, flush=True)
                continue
            new = last_json(done.stdout)
            keys = {(r["m"], r["solver"]) for r in new}
            rows = [r for r in rows if (r["m"], r["solver"]) not in keys] + new
            _write(out, rows, args, failed)  # after every run: a kill loses only the run in flight
            for line in summarise(new).splitlines()[2:]:
                print(line, file=sys.stderr, flush=True)
    print(out.with_suffix(".md").read_text())


def _write(out: Path, rows: list[dict], args, failed: list[str]) -> None:
    head = (f"# bench_core: bcd(2) + ARAP bend, {args.iters} re-anchoring iterations per run\n\n"
            f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}. SCS eps_abs = eps_rel = {args.eps:g}, Clarabel tolerances 1e-8. "
            "Times are means per outer iteration; `solve` includes the solver's set-up. "
            "Command: `python benchmarks/bench_core.py " + " ".join(sys.argv[1:]) + "`\n\n")
    tail = "".join(f"\n- not recorded: {f}" for f in failed)
    write_results(out, rows, head + summarise(rows) + "\n" + tail + ("\n" if tail else ""))

if __name__ == "__main__":
    main()
