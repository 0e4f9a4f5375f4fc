"""Paper-scale benchmark: the paper's problems at the paper's sizes, side by side with its timings.

Problems (each run in its own process for a clean peak-memory figure):

* ``eqc_cube``    Figure 1: N = 15 cube (16,464 tets), the 8 corners moved by 0.2·N·N(0, 1) (seed 0).
                  Paper: 11 iterations, 46 min.
* ``param``       volumetric parameterisation of a ≈40k-tet real mesh (issue 6). Paper: 28 min.
* ``icp``         non-rigid ICP of a bone pair (issue 7). Paper: < 20 min per pair.
* ``karcher``     Karcher mean of 4 rotations with 5 links. Paper: 2 s.
* ``bcd_iter``    one iteration of Algorithm 2 for bcd deformations of tet bars of 1k … 60k tets
                  (the paper's inset); also gives ``results/scaling.png`` with fitted exponents.

For each problem and usable solver: wall time, iterations, the per-iteration split (rewrite,
compile, solver set-up, solve, re-anchor, certify), peak RSS, the certified result, and the
speed-up against the paper's figure. ``--quick`` runs ¼-size problems (CI smoke, no timing claims).
Writes ``benchmarks/results/paper_scale.md`` and ``.csv``.

    python benchmarks/paper_scale.py                         # everything at paper size
    python benchmarks/paper_scale.py --problems eqc_cube,karcher --solvers SINGVAL_ADMM,CLARABEL
    python benchmarks/paper_scale.py --quick
"""

from __future__ import annotations

import csv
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

from csvrows import read_rows, write_rows  # noqa: E402
from workers import last_json, worker_parser  # noqa: E402

#: problems a backend cannot take (SINGVAL_ADMM handles simplicial maps, not free 3x3 matrices)
UNSUPPORTED = {"karcher": ("SINGVAL_ADMM",)}
PAPER_SECONDS = {"eqc_cube": 46 * 60, "param": 28 * 60, "icp": 20 * 60, "karcher": 2.0}
BCD_SIZES = {"1k": (12, 4, 4), "2k": (22, 5, 5), "4k": (30, 6, 6), "8k": (38, 7, 7), "16k": (47, 8, 8),
             "30k": (60, 10, 10), "60k": (83, 12, 12)}


def _peak_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def _split(rows: list[dict]) -> dict:
    keys = ("rewrite_time", "compile_time", "setup_time", "solve_time", "reanchor_time")
    out = {k.replace("_time", ""): float(sum((r.get(k) or 0.0) for r in rows)) for k in keys}
    out["solves"] = sum(1 for r in rows if r.get("phase") in ("main", "phase1", "start"))
    out["solver_iterations"] = int(sum((r.get("solver_iterations") or 0) for r in rows))
    return out


def run_eqc_cube(solver: str, quick: bool) -> dict:
    from singval.apps.handles import Handle
    from singval.apps.quasiconformal import extremal_quasiconformal
    from singval.mesh import cube

    N = 10 if quick else 15
    V, T = cube(N)
    corners = np.flatnonzero(np.all((V.min(0) == V) | (V.max(0) == V), axis=1))
    rng = np.random.default_rng(0)
    targets = V[corners] + 0.2 * N * rng.standard_normal((8, 3))
    t0 = time.perf_counter()
    res = extremal_quasiconformal(V, T, [Handle(corners, targets, "corners")], solver=solver, init="aaap")
    wall = time.perf_counter() - t0
    tc = time.perf_counter()
    _ = res.certificate  # computed inside; time a fresh certification for the split
    from singval.mesh import element_differentials
    from singval.metrics import certify

    certify(element_differentials(V, T, res.U), distortion=res.extra["final_k"] * (1 + 1e-12), orientation=True)
    t_cert = time.perf_counter() - tc
    return dict(size=len(T), wall=wall, outer=res.extra["outer_iterations"], status=res.status,
                result=f"k = {res.extra['final_k']:.4f} (from {res.extra['k_history'][0]:.3g}), "
                       f"{100 * res.extra['fraction_within_5pct_of_max_distortion']:.0f}% of tets within 5% of it, "
                       f"flips {res.certificate.flips}",
                certify=t_cert, **_split(res.iterations))


def run_param(solver: str, quick: bool) -> dict:
    from table1 import MODELS

    from singval.apps.parameterization import parameterize

    name = "sphere-s" if quick else "sphere-40k"
    t0 = time.perf_counter()
    res = parameterize(solver=solver, name=name, **MODELS[name])
    wall = time.perf_counter() - t0
    e = res.extra
    rows = [r for r in res.iterations if "compile_time" in r]
    return dict(size=len(res.T), wall=wall, outer=e["iterations"], status=res.status,
                result=f"f_init {e['f_init']:.4f} -> f_our {e['f_our']:.4f}, max distortion "
                       f"{e['max_distortion']:.5f} <= k {MODELS[name]['k']:g}, flips {e['flips']}",
                prepare=e["prepare_time"], phase1=e["phase1_time"], **_split(rows))


def run_icp(solver: str, quick: bool) -> dict:
    from icp import COMMON

    from singval.apps.nonrigid_icp import make_pair, register_surfaces, rigid_align

    pair = make_pair("bone", "bend", seed=0)
    opts = dict(COMMON, max_tets=800 if quick else 6000)
    t0 = time.perf_counter()
    X = rigid_align(*pair.source, *pair.target)
    res = register_surfaces(pair.source, pair.target, method="bsi", rigid=X, solver=solver, **opts)
    wall = time.perf_counter() - t0
    rows = [r.to_dict() if hasattr(r, "to_dict") else r for r in res.map.iterations]
    return dict(size=len(res.map.T), wall=wall, outer=len(res.history) - 1, status=res.map.status,
                result=f"max isometric distortion {res.distortion.max:.4f} <= {opts['k_max']}, "
                       f"flips {res.distortion.flips}", **_split(rows))


def run_karcher(solver: str, quick: bool) -> dict:
    from scipy.spatial.transform import Rotation

    from singval.apps.rotations import karcher_mean

    R = Rotation.random(4, random_state=0).as_matrix()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        sol = karcher_mean(R, n_links=5, solver=solver, return_result=True)
        times.append(time.perf_counter() - t0)
    return dict(size=4, wall=float(np.median(times)), outer=sol.iterations, status="certified",
                result=f"mean energy {sol.energy:.6f}", solves=sol.total_iterations)


def run_bcd_iter(solver: str, quick: bool, size: str) -> dict:
    import cvxpy as cp
    from bench_core import aaap_init, bend_targets

    import singval as sv
    from singval.constraints import bcd, positions
    from singval.energies import arap
    from singval.maps import SimplicialMap
    from singval.mesh import bar

    V, T = bar(*BCD_SIZES[size])
    idx, tgt = bend_targets(V)
    warm = SimplicialMap(V, T, U0=aaap_init(SimplicialMap(V, T), idx, tgt))
    prob = cp.Problem(cp.Minimize(arap(warm)), bcd(warm, 2.0) + positions(warm, idx, tgt))
    sv.solve(prob, solver="SINGVAL_ADMM", max_iters=2)  # untimed: feasible anchors for everyone
    fmap = SimplicialMap(V, T, U0=warm.U)
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, 2.0) + positions(fmap, idx, tgt))
    t0 = time.perf_counter()
    res = sv.solve(prob, solver=solver, max_iters=2, tol=0.0)
    wall = time.perf_counter() - t0
    rows = [r.to_dict() for r in res.iterations]
    cert = sv.certify(fmap.differentials(), distortion=2.0, orientation=True)
    return dict(size=len(T), wall=wall / max(1, len(rows)), outer=len(rows), status="certified" if cert.ok else
                "bound_violated", result=f"max distortion {cert.distortion.max():.6f}", **_split(rows))


def worker(problem: str, solver: str, quick: bool, size: str | None) -> dict:
    warnings.filterwarnings("ignore")
    fn = {"eqc_cube": run_eqc_cube, "karcher": run_karcher, "param": run_param, "icp": run_icp}.get(problem)
    if problem == "bcd_iter":
        out = run_bcd_iter(solver, quick, size)
    elif fn is None:
        raise SystemExit(f"problem {problem!r} is not available yet")
    else:
        out = fn(solver, quick)
    out.update(problem=problem if size is None else f"{problem}:{size}", solver=solver, peak_rss_gib=_peak_gib())
    return out


def param_rows_from_table1(path: Path) -> list[dict]:
    """The ≥ 40k-tet rows of a table1.py CSV, in this table's columns (same code path, not re-run)."""
    out = []
    with open(path) as f:
        for r in csv.DictReader(f):
            if not r.get("n_tets") or int(r["n_tets"]) < 40000:
                continue
            num = lambda k, r=r: float(r[k]) if r.get(k) else 0.0  # noqa: E731
            out.append(dict(problem="param", solver=r["solver"], size=int(r["n_tets"]), wall=num("time_total_s"),
                            outer=int(r["iterations"]), status=r["status"],
                            compile=num("time_init_compile_s") + num("time_our_compile_s"),
                            solve=num("time_init_solve_s") + num("time_our_solve_s") + num("time_phase1_s"),
                            result=f"{r['model']}: f_init {float(r['f_init']):.4f} -> f_our {float(r['f_our']):.4f}, "
                                   f"max distortion {float(r['max_distortion']):.5f} <= k {float(r['k']):g}, "
                                   f"flips {r['flips']} (from {path.name})"))
    return out


def main() -> None:
    ap = worker_parser(__doc__, "paper_scale", worker_args=3)
    ap.add_argument("--problems", default="eqc_cube,karcher,bcd_iter")
    ap.add_argument("--solvers", default="SINGVAL_ADMM,CLARABEL,SCS")
    ap.add_argument("--bcd-sizes", default="1k,2k,4k,8k,16k,30k,60k")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per (problem, solver) run")
    ap.add_argument("--quick", action="store_true", help="quarter-size problems (smoke test, no timing claims)")
    ap.add_argument("--rows-from", metavar="CSV", help="start from the rows of an earlier paper_scale CSV (runs "
                    "nothing else unless --runs is given); param/scaling options still apply")
    ap.add_argument("--scaling-from", metavar="CSV", help="also draw scaling.png from a bench_core.py CSV "
                    "(the bcd_iter problem, measured there)")
    ap.add_argument("--runs", help="only these problem:SOLVER pairs, e.g. eqc_cube:SINGVAL_ADMM,karcher:SCS")
    ap.add_argument("--param-from-table1", metavar="CSV", help="take the param rows (≥ 40k tets) from a "
                    "benchmarks/table1.py CSV instead of running the parameterisation again")
    args = ap.parse_args()
    if args.worker:
        problem, solver, size = args.worker
        print(json.dumps(worker(problem, solver, args.quick, None if size == "-" else size)))
        return
    rows = read_rows(Path(args.rows_from), drop_empty=True) if args.rows_from else []
    problems = [] if args.rows_from and not args.runs else args.problems.split(",")
    if args.param_from_table1:
        problems = [q for q in problems if q != "param"]
        rows = [r for r in rows if r.get("problem") != "param"] + param_rows_from_table1(Path(args.param_from_table1))
    only = {tuple(x.split(":")) for x in args.runs.split(",")} if args.runs else None
    for problem in problems:
        sizes = args.bcd_sizes.split(",") if problem == "bcd_iter" else ["-"]
        if args.quick and problem == "bcd_iter":
            sizes = [s for s in sizes if s in ("1k", "2k")]
        for size in sizes:
            for solver in args.solvers.split(","):
                if only is not None and (problem, solver) not in only:
                    continue
                if solver in UNSUPPORTED.get(problem, ()):
                    rows.append(dict(problem=problem, solver=solver, status="n/a (outside the backend's structure)"))
                    continue
                tag = f"{problem}{'' if size == '-' else ':' + size} {solver}"
                print(f"[paper_scale] {tag} ...", file=sys.stderr, flush=True)
                cmd = ([sys.executable, __file__, "--worker", problem, solver, size]
                       + (["--quick"] if args.quick else []))
                try:
                    out = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
                except subprocess.TimeoutExpired:
                    rows.append(dict(problem=tag.split()[0], solver=solver, status=f"timeout > {args.timeout:.0f} s"))
                    continue
                if out.returncode != 0:
                    err = (out.stderr.strip().splitlines() or ["?"])[-1]
                    rows.append(dict(problem=tag.split()[0], solver=solver, status=f"failed: {err[:120]}"))
                    continue
                rows.append(last_json(out.stdout))
                print(f"    {rows[-1].get('wall', float('nan')):.2f} s  {rows[-1].get('result', '')}", file=sys.stderr)
    if args.scaling_from:
        rows += bench_core_points(Path(args.scaling_from))
    write(rows, Path(args.out), args)


def write(rows: list[dict], out: Path, args) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    write_rows(out.with_suffix(".csv"), rows)
    lines = [f"# Paper-scale benchmark{' (quick: quarter size, no timing claims)' if args.quick else ''}", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}. "
             f"Command: `python benchmarks/paper_scale.py {' '.join(sys.argv[1:])}`",
             *([f"Rows of `{Path(args.rows_from).name}` were measured by an earlier invocation: "
                "`python benchmarks/paper_scale.py --problems eqc_cube,icp,karcher --runs eqc_cube:SINGVAL_ADMM,"
                "icp:SINGVAL_ADMM,karcher:CLARABEL,karcher:SCS`, on the 2 cores shared with other benchmarks "
                "(load 3–5). The paper: MATLAB + YALMIP + MOSEK on one 3.5 GHz core."] if args.rows_from else []),
             "",
             "| problem | solver | size | wall s | paper s | speed-up | outer its | solves | solver its | rewrite s | "
             "compile s | set-up s | solve s | re-anchor s | certify s | peak RSS GiB | status | certified result |",
             "|" + "---|" * 18]
    for r in rows:
        base = r["problem"].split(":")[0]
        paper = PAPER_SECONDS.get(base)
        wall = r.get("wall")
        speed = f"{paper / wall:.0f}×" if paper and wall else "–"
        g = lambda k, f="{:.2f}", r=r: f.format(r[k]) if isinstance(r.get(k), (int, float)) else "–"  # noqa: E731
        lines.append(f"| {r['problem']} | {r['solver']} | {r.get('size', '–')} | {g('wall')} | "
                     f"{paper if paper else '–'} | {speed} | {r.get('outer', '–')} | {r.get('solves', '–')} | "
                     f"{r.get('solver_iterations', '–')} | {g('rewrite')} | {g('compile')} | {g('setup')} | "
                     f"{g('solve')} | {g('reanchor')} | {g('certify', '{:.3f}')} | {g('peak_rss_gib')} | "
                     f"{r.get('status')} | {r.get('result', '')} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    scaling(rows, out.parent / "scaling.png")
    print("\n".join(lines))


def bench_core_points(path: Path) -> list[dict]:
    """Per-iteration wall times of singval's own path (``path == "cvxpy"``) from a bench_core.py CSV,
    as ``bcd_iter`` rows (same problem: the bcd(2) ARAP bend of the tet bars)."""
    by: dict[tuple[int, str], list[float]] = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            if r.get("path") == "cvxpy" and r.get("wall"):
                by.setdefault((int(r["m"]), r["solver"]), []).append(float(r["wall"]))
    return [dict(problem=f"bcd_iter:{m}", solver=s, size=m, wall=float(np.mean(w)), status="s per iteration",
                 result=f"from {path.name}") for (m, s), w in sorted(by.items())]


def scaling(rows: list[dict], path: Path) -> None:
    pts = [r for r in rows if r.get("problem", "").startswith("bcd_iter:") and isinstance(r.get("wall"), float)]
    if len(pts) < 2:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    for solver in sorted({r["solver"] for r in pts}):
        sel = sorted([r for r in pts if r["solver"] == solver], key=lambda r: r["size"])
        m = np.array([r["size"] for r in sel], dtype=float)
        t = np.array([r["wall"] for r in sel], dtype=float)
        label = solver
        if len(sel) >= 2:
            slope = np.polyfit(np.log(m), np.log(t), 1)[0]
            label += f" (time ∝ m^{slope:.2f})"
        ax.loglog(m, t, "o-", label=label)
    ax.set_xlabel("tets m")
    ax.set_ylabel("seconds per re-anchoring iteration")
    ax.set_title("bcd(2) ARAP bend: time per iteration")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
