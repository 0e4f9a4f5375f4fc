"""Scale benchmark: a twisted and bent tet bar, ARAP + bcd(3), SINGVAL_ADMM, 2k to 1M tets.

The bar (about 5:1:1) has its x-min slice fixed; its x-max slice is turned by 180° about the bar's
axis and carried round a half circle (rotated by 180° and moved back beside the fixed end). The
start map is that closed-form twist-and-bend itself (no phase-I: it meets bcd(3)), and the handles
are its end slices, so every size starts feasible and the loop relaxes ARAP under the bound.

Each size runs in its own process under ``prlimit --as`` (an out-of-memory run kills only
itself) with a wall-time limit; sizes that do not fit or do not finish are reported as such.
Records per size: time per re-anchoring iteration, ADMM iterations per solve, outer iterations to
the loop's tolerance, total time, peak RSS, the certified max distortion and flips (numpy SVD of
the final map), the machine's load. Writes ``results/scale.{csv,md,png}``.

    python benchmarks/scale.py --sizes 2k,8k,30k,60k
    python benchmarks/scale.py --sizes 250k --append --timeout 1800 --mem-gib 12
"""

from __future__ import annotations

import argparse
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

#: vertex grids (nx, ny, nz) of one shape (length 6 × width): 6 (nx-1)(ny-1)(nz-1) tets
SIZES = {f"{k}": (6 * a + 1, a + 1, a + 1) for k, a in
         (("2k", 4), ("8k", 6), ("30k", 9), ("60k", 12), ("250k", 19), ("1M", 30))}
K = 3.0
#: the bent axis is a half circle of this fraction of the bar's length (end moved back and in)
ARC = 0.8


def twist_bend(V: np.ndarray, arc: float = ARC) -> np.ndarray:
    """The closed-form start: twist by ``π x / L`` about the axis, bend the axis round a half circle
    of length ``arc L`` (so the bar is also shortened)."""
    lo, hi = V.min(0), V.max(0)
    L = hi[0] - lo[0]
    c = 0.5 * (lo + hi)
    s = (V[:, 0] - lo[0]) / L  # 0 .. 1 along the bar
    y, z = V[:, 1] - c[1], V[:, 2] - c[2]
    phi = np.pi * s
    yt = np.cos(phi) * y - np.sin(phi) * z
    zt = np.sin(phi) * y + np.cos(phi) * z
    R = arc * L / np.pi  # half circle of length arc L
    psi = np.pi * s
    # arc centre at (lo_x, c_y + R); the local +y direction points to the centre
    px = lo[0] + (R - yt) * np.sin(psi)
    py = c[1] + R - (R - yt) * np.cos(psi)
    return np.column_stack([px, py, zt + c[2]])


def problem(size: str, k: float = K):
    import cvxpy as cp

    from singval.constraints import bcd, positions
    from singval.energies import arap
    from singval.maps import SimplicialMap
    from singval.mesh import bar

    mesh = bar(*SIZES[size])
    V, T = mesh.vertices, mesh.elements
    U0 = twist_bend(V)
    ends = np.flatnonzero((V[:, 0] <= V[:, 0].min() + 0.5) | (V[:, 0] >= V[:, 0].max() - 0.5))
    fmap = SimplicialMap(V, T, U0=U0)
    prob = cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, k) + positions(fmap, ends, U0[ends]))
    return fmap, prob, ends


def run_size(size: str, outer: int, options: dict, k: float = K) -> dict:
    warnings.filterwarnings("ignore")
    import singval as sv

    t0 = time.perf_counter()
    fmap, prob, ends = problem(size, k)
    U0 = fmap.U.copy()
    t_build = time.perf_counter() - t0
    start = sv.certify(fmap.differentials(), distortion=k, orientation=True)
    t1 = time.perf_counter()

    def progress(rec) -> None:  # one line per solve on stderr (the driver logs it to a file)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
        print(f"[{size}] {rec.phase} {rec.index}: {rec.status} f={rec.objective:.8g} admm={rec.solver_iterations} "
              f"solve={rec.solve_time:.2f}s wall={time.perf_counter() - t1:.1f}s rss={rss:.2f}GiB "
              f"load={os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)

    res = sv.solve(prob, solver="SINGVAL_ADMM", max_iters=outer, phase1="auto", solver_options=options,
                   callback=progress)
    total = time.perf_counter() - t1
    its = res.main_iterations
    cert = sv.certify(fmap.differentials(), distortion=k, orientation=True)
    n_admm = [r.solver_iterations for r in its]
    solve = [r.solve_time for r in its]
    return dict(size=size, k=k, m=fmap.m, n=fmap.n, outer=len(its), converged=len(its) < outer, status=res.status,
                build_s=t_build, total_s=total, s_per_outer=float(np.mean(solve)),
                admm_iters_mean=float(np.mean(n_admm)), admm_iters_first=n_admm[0],
                ms_per_admm_iter=(1e3 * float(np.sum(solve)) / int(np.sum(n_admm))) if np.sum(n_admm) else float("nan"),
                objective=res.objective, start_distortion=float(start.distortion.max()),
                max_distortion=float(cert.distortion.max()), flips=int(cert.flips), certified=bool(cert.ok),
                handle_error=float(np.abs(fmap.U[ends] - U0[ends]).max()), phase1=res.phase1_slack is not None,
                peak_rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                wall_per_outer=total / max(1, len(its)), solve_s=json.dumps([round(t, 2) for t in solve]),
                admm_iters=json.dumps(n_admm), load=os.getloadavg()[0], options=json.dumps(options))


def summarise(rows: list[dict]) -> str:
    lines = ["| tets | outer iters | converged | ADMM iters / solve | ms / ADMM iter | solve s / re-anchoring | "
             "wall s / re-anchoring | total s | peak RSS GiB | KiB / tet | max distortion (k = 3) | flips | "
             "certified | load |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (int(r["m"]) if r.get("m") not in (None, "") else 0)):
        if r.get("failed"):
            lines.append(f"| {r['size']} ({r.get('m', '')}) | {r['failed']} |" + " |" * 12)
            continue
        kib = float(r["peak_rss_gib"]) * 2**20 / int(r["m"])
        lines.append(f"| {r['m']} | {r['outer']} | {r['converged']} | {float(r['admm_iters_mean']):.0f} | "
                     f"{_ms_text(r)} | {float(r['s_per_outer']):.2f} | "
                     f"{float(r['total_s']) / int(r['outer']):.2f} | {float(r['total_s']):.0f} | "
                     f"{float(r['peak_rss_gib']):.2f} | {kib:.1f} | {float(r['max_distortion']):.6f} | {r['flips']} | "
                     f"{r['certified']} | {float(r['load']):.1f} |")
    return "\n".join(lines)


def ms_per_admm_iter(r: dict) -> float:
    """A row's ms per ADMM iteration; NaN when its solves ran none (every solve a free step)."""
    return float(r["ms_per_admm_iter"]) if float(r["admm_iters_mean"]) > 0 else float("nan")


def _ms_text(r: dict) -> str:
    ms = ms_per_admm_iter(r)
    return f"{ms:.1f}" if np.isfinite(ms) else "- (free steps)"


#: the series of the plot and the fits: (label, value of a row)
SERIES = (("solve s / re-anchoring", lambda r: float(r["s_per_outer"])),
          ("wall s / re-anchoring", lambda r: float(r["total_s"]) / int(r["outer"])),
          ("ms / ADMM iteration", ms_per_admm_iter))


def plot(rows: list[dict], path: Path) -> str:
    """Log-log plot of the series against m; the fitted exponents from 8k tets, as a sentence."""
    from singval.viz.figure import new_figure, save_png

    ok = sorted((r for r in rows if not r.get("failed")), key=lambda r: int(r["m"]))
    if len(ok) < 2:
        return ""
    m = np.array([int(r["m"]) for r in ok], dtype=float)
    sel = m >= 7000
    fig = new_figure(5, 4)
    ax = fig.add_subplot()
    fits = []
    for label, value in SERIES:
        t = np.array([value(r) for r in ok])
        fin = sel & np.isfinite(t)
        if not np.isfinite(t).any():
            continue  # no ADMM iterations at any size
        slope = float(np.polyfit(np.log(m[fin]), np.log(t[fin]), 1)[0]) if fin.sum() >= 2 else float("nan")
        fits.append(f"{label} ∝ m^{slope:.2f}")
        ax.loglog(m, t, "o-", label=f"{label} (slope {slope:.2f} from 8k)")
    wall = np.array([SERIES[1][1](r) for r in ok])
    ax.loglog(m, wall[sel][0] * m / m[sel][0], "k:", label="∝ m (through the 8k wall time)")
    ax.set_xlabel("tets m")
    ax.set_ylabel("seconds (ms for the ADMM iteration)")
    ax.legend(fontsize=7)
    save_png(fig, path)
    return ", ".join(fits)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="2k,8k,30k,60k")
    ap.add_argument("--outer", type=int, default=50, help="cap on re-anchoring iterations")
    ap.add_argument("--timeout", type=float, default=1800.0, help="wall seconds per size")
    ap.add_argument("--mem-gib", type=float, default=8.0, help="address-space limit per size (prlimit --as)")
    ap.add_argument("--options", default="{}", help="SINGVAL_ADMM options as JSON")
    ap.add_argument("--out", default=str(HERE / "results" / "scale"))
    ap.add_argument("--append", action="store_true")
    ap.add_argument("--from-peers", help="also take singval's rows of this peers.py CSV (same run_size, own "
                    "process), for sizes not run here")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(run_size(args.worker, args.outer, json.loads(args.options))))
        return
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = read_rows(out.with_suffix(".csv"), missing_ok=True) if args.append else []
    if args.from_peers:
        peers = [dict(r, run=f"peers.py ({args.from_peers})") for r in read_rows(Path(args.from_peers))
                 if r["method"] == "singval"]
        rows = [r for r in rows if r["size"] not in {p["size"] for p in peers}] + peers
    for size in [s for s in args.sizes.split(",") if s]:  # --sizes "": rewrite the table from the CSV
        nx, ny, nz = SIZES[size]
        m = 6 * (nx - 1) * (ny - 1) * (nz - 1)
        cmd = ["prlimit", f"--as={int(args.mem_gib * 2**30)}", sys.executable, __file__, "--worker", size,
               "--outer", str(args.outer), "--options", args.options]
        print(f"[scale] {size} ({m} tets) ...", file=sys.stderr, flush=True)
        try:
            log = out.parent / f"{out.name}_{size}.log"
            with open(log, "w") as err:
                done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=err, text=True, timeout=args.timeout,
                                      check=False)
            if done.returncode:
                row = dict(size=size, m=m, failed=f"exit {done.returncode} under --as {args.mem_gib:g} GiB: "
                           + (log.read_text().strip().splitlines() or [""])[-1][:80])
            else:
                row = json.loads(done.stdout.strip().splitlines()[-1])
        except subprocess.TimeoutExpired:
            row = dict(size=size, m=m, failed=f"not finished in {args.timeout:.0f} s")
        row["run"] = "scale.py " + " ".join(sys.argv[1:])
        rows = [r for r in rows if r["size"] != size] + [row]
        _write(out, rows, args)
        print(summarise([row]).splitlines()[-1], file=sys.stderr, flush=True)
    _write(out, rows, args)
    print(out.with_suffix(".md").read_text())


def _write(out: Path, rows: list[dict], args) -> None:
    write_rows(out.with_suffix(".csv"), rows)
    slope = plot(rows, out.with_suffix(".png"))
    head = (f"# scale: twisted and bent bar, ARAP + bcd({K:g}), SINGVAL_ADMM\n\n"
            f"Machine: {platform.machine()}, {os.cpu_count()} cores shared with other jobs (load in the last "
            f"column: 1-min load average at the end of the size's run), Python {platform.python_version()}. "
            f"Outer cap {args.outer}; converged = the loop stopped before the cap. Command: "
            "`python benchmarks/scale.py " + " ".join(sys.argv[1:]) + "`\n\n")
    foot = f"\nLog-log fits from 8k tets (`scale.png`): {slope}.\n" if slope else ""
    runs = sorted({str(r.get("run") or "") for r in rows} - {""})
    if len(runs) > 1:
        foot += "\nRows from these runs (each size in its own process):\n\n" + "".join(
            f"- {', '.join(str(r['m']) for r in rows if r.get('run') == run)} tets: `{run}`\n" for run in runs)
    out.with_suffix(".md").write_text(head + summarise(rows) + "\n" + foot)


if __name__ == "__main__":
    main()
