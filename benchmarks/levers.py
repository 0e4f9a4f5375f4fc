"""Performance levers on/off (issue "Paper-scale performance", item 2).

The problem is ``bench_core``'s bcd(2)-constrained ARAP bend of a tet bar (``bar(22, 5, 5)``,
2,016 tets). Every variant starts from the same feasible map: ``paper_scale.run_bcd_iter``'s
untimed warm-up (AAAP, then two SINGVAL_ADMM re-anchoring iterations), computed once per size in
its own process and handed to the workers as a ``.npy`` file. Each variant then runs
``singval.solve(..., solver="SCS", max_iters=4, tol=0)`` in a fresh process and records the total
wall, the per-iteration split summed (rewrite, compile, solver set-up, solve, re-anchor), the SCS
iterations, the final ARAP objective, the handle error and the certified max distortion
(``singval.certify(fmap.differentials(), distortion=2.0, orientation=True)``), plus peak RSS.

Levers:

1. warm start across re-anchoring iterations (``warm_start=True`` / ``False``);
2. tolerance schedule, emulated from the public API (``solve`` has no schedule option):
   ``preset="low"`` for 3 iterations, then a new ``SimplicialMap`` at the result and
   ``preset="default"`` for 1 or 2 more; against ``default`` and ``high`` throughout;
3. SCS settings through ``solver_options`` (scs 3.x names: ``acceleration_lookback``, ``scale``,
   ``adaptive_scale``, ``normalize``; plus ``linear_solver``);
4. rebuild vs reuse of the anchor-independent parts: the measured share of rewrite + compile
   per iteration (the code rebuilds the problem with constant anchors every iteration);
5. Clarabel vs SCS at 1k / 2k / 4k tets, ``max_iters=2``.

Writes ``benchmarks/results/levers.md`` (rendered by ``levers_report.py``) and ``levers.csv``.

    python benchmarks/levers.py                       # everything (~17 min on 2 shared cores)
    python benchmarks/levers.py --only baseline,no_warm              # a subset, to a fresh levers.md/.csv
    python benchmarks/levers.py --only no_warm --merge               # re-run variants into the existing results
    python benchmarks/levers.py --from-csv --conclusions notes.json  # re-render levers.md with conclusions
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from csvrows import write_rows  # noqa: E402
from levers_report import load_csv, report  # noqa: E402
from workers import last_json, worker_parser  # noqa: E402

SIZES = {"1k": (12, 4, 4), "2k": (22, 5, 5), "4k": (30, 6, 6)}
C = 2.0

#: key -> (lever, label, spec). spec: size, solver, stages [(tolerance, iters)], warm_start, opts
VARIANTS: dict[str, tuple[str, str, dict]] = {}


def _v(key, lever, label, size="2k", solver="SCS", stages=(("default", 4),), warm_start=True, opts=None,
       anchor_mode="auto", timeout=None):
    VARIANTS[key] = (lever, label, dict(size=size, solver=solver, stages=[list(s) for s in stages],
                                        warm_start=warm_start, opts=opts or {}, anchor_mode=anchor_mode,
                                        timeout=timeout))


_v("baseline", "baseline", "defaults: warm_start=True, tolerance=default ×4, SCS defaults")
_v("no_warm", "1 warm start", "warm_start=False", warm_start=False)
_v("tol_high", "2 tolerance", "high ×4", stages=(("high", 4),))
_v("tol_low", "2 tolerance", "low ×4", stages=(("low", 4),))
_v("sched_3_1", "2 tolerance", "low ×3 → default ×1 (new map at the result)", stages=(("low", 3), ("default", 1)))
_v("sched_3_2", "2 tolerance", "low ×3 → default ×2 (new map at the result)", stages=(("low", 3), ("default", 2)))
_v("lookback0", "3 SCS options", "acceleration_lookback=0 (no Anderson acceleration)",
   opts={"acceleration_lookback": 0})
_v("scale10", "3 SCS options", "scale=10, adaptive_scale=True", opts={"scale": 10.0})
_v("noadapt", "3 SCS options", "scale=0.1, adaptive_scale=False", opts={"adaptive_scale": False})
_v("scale1_noadapt", "3 SCS options", "scale=1, adaptive_scale=False", opts={"scale": 1.0, "adaptive_scale": False})
_v("scale10_noadapt", "3 SCS options", "scale=10, adaptive_scale=False",
   opts={"scale": 10.0, "adaptive_scale": False})
_v("nonormalize", "3 SCS options", "normalize=False", opts={"normalize": False})
for _size in SIZES:
    for _solver in ("CLARABEL", "SCS"):
        _v(f"x_{_size}_{_solver}", "5 crossover", f"{_solver} {_size}", size=_size, solver=_solver,
           stages=(("default", 2),))
_v("param_1k", "4 reuse", "anchor_mode='parameter' (anchors as CVXPY Parameters: one DPP compile, then reuse), "
   "CLARABEL", size="1k", solver="CLARABEL", stages=(("default", 2),), anchor_mode="parameter", timeout=60)
_v("baseline_repeat", "baseline", "baseline again at the end (noise on the shared machine)")


def _problem(V, T, U0, idx, tgt):
    import cvxpy as cp

    from singval.constraints import bcd, positions
    from singval.energies import arap
    from singval.maps import SimplicialMap

    fmap = SimplicialMap(V, T, U0=U0)
    return fmap, cp.Problem(cp.Minimize(arap(fmap)), bcd(fmap, C) + positions(fmap, idx, tgt))


def _mesh(size):
    from bench_core import bend_targets

    from singval.mesh import bar

    mesh = bar(*SIZES[size])
    V, T = mesh.vertices, mesh.elements
    idx, tgt = bend_targets(V)
    return V, T, idx, tgt


def prep(size: str, path: str) -> dict:
    """paper_scale.run_bcd_iter's untimed warm-up: AAAP, then 2 SINGVAL_ADMM iterations (feasible anchors)."""
    warnings.filterwarnings("ignore")
    from bench_core import aaap_init

    import singval as sv
    from singval.maps import SimplicialMap

    V, T, idx, tgt = _mesh(size)
    t0 = time.perf_counter()
    warm, prob = _problem(V, T, aaap_init(SimplicialMap(V, T), idx, tgt), idx, tgt)
    sv.solve(prob, solver="SINGVAL_ADMM", max_iters=2)
    np.save(path, warm.U)
    cert = sv.certify(warm.differentials(), distortion=C, orientation=True)
    return dict(size=size, m=len(T), prep_s=time.perf_counter() - t0, start_max_distortion=float(cert.distortion.max()),
                start_ok=bool(cert.ok))


def run_variant(key: str, u0_path: str, budget: float) -> dict:
    warnings.filterwarnings("ignore")
    import singval as sv

    lever, label, spec = VARIANTS[key]
    V, T, idx, tgt = _mesh(spec["size"])
    U = np.load(u0_path)
    fmap, prob = _problem(V, T, U, idx, tgt)  # untimed, as in paper_scale
    iters, restage, results, stopped = [], 0.0, [], False
    t0 = time.perf_counter()
    for s, (tolerance, n) in enumerate(spec["stages"]):
        if stopped:
            break
        if s > 0:  # emulated schedule: continue from the result with a fresh map/problem (timed)
            tr = time.perf_counter()
            fmap, prob = _problem(V, T, fmap.U, idx, tgt)
            restage += time.perf_counter() - tr

        def callback(rec, s=s, tolerance=tolerance):
            nonlocal stopped
            d = rec.to_dict()
            d.update(stage=s, tolerance=tolerance)
            print("ITER " + json.dumps(d), flush=True)  # survives a hard timeout
            stopped = time.perf_counter() - t0 > budget  # CPU budget of this machine: stop after this iteration
            return stopped

        res = sv.solve(prob, solver=spec["solver"], max_iters=n, tol=0.0, preset=tolerance,
                       warm_start=spec["warm_start"], solver_options=dict(spec["opts"]), callback=callback,
                       anchor_mode=spec["anchor_mode"])
        results.append(res)
        for r in res.iterations:
            d = r.to_dict()
            d.update(stage=s, tolerance=tolerance)
            iters.append(d)
    wall = time.perf_counter() - t0
    planned = sum(n for _, n in spec["stages"])
    cert = sv.certify(fmap.differentials(), distortion=C, orientation=True)
    handle_err = float(np.abs(fmap.U[idx] - tgt).max())
    def tot(k):
        return float(sum((r.get(k) or 0.0) for r in iters))
    return dict(key=key, lever=lever, label=label, size=spec["size"], m=len(T), solver=spec["solver"],
                outer=len(iters), planned=planned, budget_stop=stopped and len(iters) < planned,
                settings=json.dumps(dict(stages=spec["stages"], warm_start=spec["warm_start"], opts=spec["opts"],
                                         anchor_mode=spec["anchor_mode"])), wall=wall, restage=restage,
                rewrite=tot("rewrite_time"),
                compile=tot("compile_time"), setup=tot("setup_time"), solve=tot("solve_time"),
                reanchor=tot("reanchor_time"), solver_iterations=int(tot("solver_iterations")),
                objective=float(results[-1].objective), loop_status=results[-1].status,
                solver_statuses="/".join(str(r["status"]).replace("optimal_inaccurate", "inacc")
                                         .replace("optimal", "opt") for r in iters),
                max_distortion=float(cert.distortion.max()), certified=bool(cert.ok), flips=int(cert.flips),
                worst_violation=float(cert.worst_violation), handle_err=handle_err,
                peak_rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, iterations=iters)


# ------------------------------------------------------------------------------------- report
def _run_worker(k: str, args: argparse.Namespace, tmp: Path) -> dict:
    """One variant in a fresh process: its summary row, or a row with the error (killed, failed)."""
    lever, label, spec = VARIANTS[k]
    print(f"[levers] {k}: {label} ...", file=sys.stderr, flush=True)
    limit = min(args.timeout, spec["timeout"] or args.timeout)
    try:
        p = subprocess.run([sys.executable, __file__, "--worker", k, str(tmp / f"U0_{spec['size']}.npy"),
                            "--budget", str(args.budget)], capture_output=True, text=True, timeout=limit)
    except subprocess.TimeoutExpired as exc:
        raw = exc.output or b""
        raw = raw.decode(errors="replace") if isinstance(raw, bytes) else raw
        done = [ln for ln in raw.splitlines() if ln.startswith("ITER ")]
        its = [json.loads(ln[5:]) for ln in done]
        row = dict(key=k, lever=lever, label=label, size=spec["size"], solver=spec["solver"],
                   error=f"killed at {limit:.0f} s after {len(its)} outer iteration(s)"
                         + (" (" + ", ".join(f"{d['solver_iterations']} SCS its/{d['solve_time']:.0f} s"
                                             for d in its) + ")" if its else ""))
        print("    " + row["error"], file=sys.stderr)
        return row
    if p.returncode != 0:
        err = (p.stderr.strip().splitlines() or ["?"])[-1][:160]
        print("    " + err, file=sys.stderr)
        return dict(key=k, lever=lever, label=label, size=spec["size"], solver=spec["solver"],
                    error=f"failed: {err}")
    r = last_json(p.stdout)
    print(f"    wall {r['wall']:.1f} s, {r['solver_iterations']} solver its, obj {r['objective']:.6f}, "
          f"max dist {r['max_distortion']:.6f} {'ok' if r['certified'] else 'NOT certified'}",
          file=sys.stderr, flush=True)
    return r


def main() -> None:
    ap = worker_parser(__doc__, "levers")
    ap.add_argument("--only", help="comma-separated variant keys (default: all)")
    ap.add_argument("--budget", type=float, default=90.0,
                    help="seconds per variant after which no further outer iteration is started")
    ap.add_argument("--timeout", type=float, default=240.0, help="hard limit per variant (kills the worker)")
    ap.add_argument("--conclusions", help="JSON file {section: text} appended under each table (from a finished run)")
    ap.add_argument("--from-csv", action="store_true", help="re-render the .md from the saved .csv, no runs")
    ap.add_argument("--merge", action="store_true",
                    help="with --only: replace those variants in the existing .csv/.md and keep the others")
    ap.add_argument("--prep", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.prep:
        print(json.dumps(prep(*args.prep)))
        return
    if args.worker:
        print(json.dumps(run_variant(*args.worker, budget=args.budget)))
        return
    out = Path(args.out)
    cmdline = "python benchmarks/levers.py " + " ".join(a for a in sys.argv[1:])
    conclusions = json.loads(Path(args.conclusions).read_text()) if args.conclusions else None
    if args.from_csv:
        rows, prep_rows, runs = load_csv(out.with_suffix(".csv"))
        out.with_suffix(".md").write_text(report(rows, prep_rows, runs, SIZES, conclusions) + "\n")
        return
    keys = args.only.split(",") if args.only else list(VARIANTS)
    tmp = Path(tempfile.mkdtemp(prefix="levers_"))
    t_all = time.perf_counter()
    rows, prep_rows = [], []
    try:
        for size in sorted({VARIANTS[k][2]["size"] for k in keys}, key=list(SIZES).index):
            print(f"[levers] warm-up {size} ...", file=sys.stderr, flush=True)
            p = subprocess.run([sys.executable, __file__, "--prep", size, str(tmp / f"U0_{size}.npy")],
                               capture_output=True, text=True, check=True)
            prep_rows.append(last_json(p.stdout))
        for k in keys:
            rows.append(_run_worker(k, args, tmp))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    total = time.perf_counter() - t_all
    out.parent.mkdir(parents=True, exist_ok=True)
    runs = [(cmdline, total)]
    if args.merge:  # replace these variants' rows in the existing results, keep the others
        old_rows, old_prep, old_runs = load_csv(out.with_suffix(".csv"))
        new = {r["key"]: r for r in rows}
        rows = [new.pop(r["key"], r) for r in old_rows] + list(new.values())
        order = list(VARIANTS)
        rows.sort(key=lambda r: order.index(r["key"]) if r["key"] in order else len(order))
        sizes = {p_["size"] for p_ in prep_rows}
        prep_rows = [p_ for p_ in old_prep if p_["size"] not in sizes] + prep_rows
        prep_rows.sort(key=lambda p_: list(SIZES).index(p_["size"]))
        runs = old_runs + runs
    flat = []
    for r in rows:
        summary = {k: v for k, v in r.items() if k != "iterations"}
        flat.append(dict(summary, iteration="all"))
        for it in r.get("iterations", []):
            flat.append(dict(key=r["key"], lever=r["lever"], label=r["label"], size=r["size"], m=r.get("m"),
                             solver=r["solver"], iteration=f"{it['stage']}.{it['index']}", tolerance=it["tolerance"],
                             phase=it["phase"], rewrite=it["rewrite_time"], compile=it["compile_time"],
                             setup=it["setup_time"], solve=it["solve_time"], reanchor=it["reanchor_time"],
                             solver_iterations=it["solver_iterations"], objective=it["objective"],
                             solver_statuses=it["status"]))
    for p_ in prep_rows:  # warm-ups and the runs' own facts, so --from-csv can re-render the report
        flat.append(dict(key=f"prep_{p_['size']}", lever="warm-up", label=json.dumps(p_), size=p_["size"],
                         m=p_["m"], iteration="prep"))
    for i, (c, t) in enumerate(runs):
        flat.append(dict(key=f"run{i}", lever="run", label=c, iteration="run", wall=t))
    fields = list(dict.fromkeys(k for r in flat for k in r))
    fields.remove("label")
    fields.append("label")
    write_rows(out.with_suffix(".csv"), flat, fields)
    text = report(rows, prep_rows, runs, SIZES, conclusions)
    out.with_suffix(".md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
