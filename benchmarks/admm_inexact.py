"""SINGVAL_ADMM before/after inexact solves (issue 17): bench_core's bcd(2) + ARAP bend, per-solve ADMM counts.

For each size and variant (each in its own process, one after the other, so the ratios are of one run on
the same machine), the same untimed start as ``bench_core.py`` (AAAP, then two SINGVAL_ADMM iterations),
then ``--outer`` re-anchoring iterations (``--tol 0``: exactly that many; default: the loop's own tolerance)
with the variant's options. Records the ADMM iterations and seconds of every solve, how many solves stopped
inexactly, the final objective, the certified max distortion (numpy SVD) and flips, peak RSS and the load.
Variants: ``exact`` = ``{"inexact": false}`` (the iteration before issue 17's inexact solves), ``default``
= ``{}`` (inexact solves from 20k tets), ``forced`` = ``{"inexact": true}`` (below 20k too).
Writes ``results/admm_inexact.{csv,md}``.

    python benchmarks/admm_inexact.py --sizes 30k,60k --outer 6 --tol 0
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

from csvrows import md_row  # noqa: E402
from workers import last_json, worker_parser  # noqa: E402

VARIANTS = {"exact": {"inexact": False}, "default": {}, "forced": {"inexact": True}}


def run(size: str, variant: str, outer: int, tol: float | None) -> dict:
    warnings.filterwarnings("ignore")
    import cvxpy as cp
    from bench_core import SIZES, aaap_init, bend_targets

    import singval as sv
    from singval.constraints import bcd, positions
    from singval.energies import arap
    from singval.maps import SimplicialMap
    from singval.mesh import bar
    from singval.solvers.admm import solver as admm

    log: list[dict] = []
    real = admm.AdmmSolver.solve

    def solve(self: admm.AdmmSolver) -> dict:
        stats = real(self)
        log.append(stats)
        return stats

    admm.AdmmSolver.solve = solve  # type: ignore[method-assign]
    mesh = bar(*SIZES[size])
    V, T = mesh.vertices, mesh.elements
    idx, tgt = bend_targets(V)
    C = 2.0
    warm = SimplicialMap(V, T, U0=aaap_init(SimplicialMap(V, T), idx, tgt))
    wprob = cp.Problem(cp.Minimize(arap(warm)), bcd(warm, C) + positions(warm, idx, tgt))
    sv.solve(wprob, solver="SINGVAL_ADMM", max_iters=2, phase1="auto", solver_options={"inexact": False})
    log.clear()
    fmap = SimplicialMap(V, T, U0=warm.U)
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, C) + positions(fmap, idx, tgt))
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    res = sv.solve(prob, solver="SINGVAL_ADMM", max_iters=outer, tol=tol, phase1="auto",
                   solver_options=VARIANTS[variant])
    total = time.perf_counter() - t0
    cert = sv.certify(fmap.differentials(), distortion=C, orientation=True)
    iters = [int(s["iterations"]) for s in log]
    secs = [float(s["time"]) for s in log]
    return dict(size=size, m=fmap.m, variant=variant, options=json.dumps(VARIANTS[variant]), outer=len(iters),
                loop_status=res.status, objective=res.objective, total_s=total, admm_total=sum(iters),
                admm_per_solve=float(np.mean(iters)), s_per_solve=float(np.mean(secs)),
                ms_per_admm_iter=1e3 * sum(secs) / max(1, sum(iters)),
                inexact_solves=sum(bool(s["inexact"]) for s in log),
                max_distortion=float(cert.distortion.max()), flips=int(cert.flips), certified=bool(cert.ok),
                peak_rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, load_start=load0,
                load_end=os.getloadavg()[0], per_solve=json.dumps(iters))


def table(rows: list[dict]) -> str:
    lines = ["| tets | variant | outer | ADMM iters / solve | ratio vs exact | s / solve | ratio vs exact | "
             "inexact solves | objective | rel. diff vs exact | max distortion (k = 2) | flips | certified | "
             "peak RSS GiB | load start-end |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ref = next((e for e in rows if e["m"] == r["m"] and e["variant"] == "exact"), r)
        ri = float(ref["admm_per_solve"]) / float(r["admm_per_solve"])
        rs = float(ref["s_per_solve"]) / float(r["s_per_solve"])
        dobj = (float(r["objective"]) - float(ref["objective"])) / abs(float(ref["objective"]))
        lines.append(md_row(r["m"], r["variant"], r["outer"], f"{float(r['admm_per_solve']):.0f}", f"{ri:.2f}x",
                            f"{float(r['s_per_solve']):.2f}", f"{rs:.2f}x", r["inexact_solves"],
                            f"{float(r['objective']):.7f}", f"{dobj:+.1e}", f"{float(r['max_distortion']):.6f}",
                            r["flips"], r["certified"], f"{float(r['peak_rss_gib']):.2f}",
                            f"{float(r['load_start']):.1f}-{float(r['load_end']):.1f}"))
    return "\n".join(lines)


def main() -> None:
    ap = worker_parser(__doc__, "admm_inexact")
    ap.add_argument("--sizes", default="30k,60k")
    ap.add_argument("--variants", default="exact,default")
    ap.add_argument("--outer", type=int, default=6)
    ap.add_argument("--tol", type=float, default=None, help="loop tolerance (0: exactly --outer iterations)")
    ap.add_argument("--mem-gib", type=float, default=8.0)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(run(args.worker[0], args.worker[1], args.outer, args.tol)))
        return
    rows = []
    out = Path(args.out)
    for size in args.sizes.split(","):
        for variant in args.variants.split(","):
            cmd = ["prlimit", f"--as={int(args.mem_gib * 2**30)}", sys.executable, __file__, "--worker", size, variant,
                   "--outer", str(args.outer)] + ([] if args.tol is None else ["--tol", str(args.tol)])
            print(f"[admm_inexact] {size} {variant} ...", file=sys.stderr, flush=True)
            done = subprocess.run(cmd, capture_output=True, text=True, check=True)
            rows.append(last_json(done.stdout))
            with open(out.with_suffix(".csv"), "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(rows[0]))
                w.writeheader()
                w.writerows(rows)
            head = (f"# SINGVAL_ADMM exact vs inexact solves: bcd(2) + ARAP bend (bench_core's problem)\n\n"
                    f"Machine: {platform.machine()}, {os.cpu_count()} cores shared with 4 other engineers' jobs "
                    "(1-min load at the start and end of each run). Variants run one after the other. "
                    "Command: `python benchmarks/admm_inexact.py " + " ".join(sys.argv[1:]) + "`\n\n")
            out.with_suffix(".md").write_text(head + table(rows) + "\n")
            print(table(rows).splitlines()[-1], file=sys.stderr, flush=True)
    print(out.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
