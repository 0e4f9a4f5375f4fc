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

Writes ``benchmarks/results/levers.md`` and ``levers.csv``.

    python benchmarks/levers.py                       # everything (~17 min on 2 shared cores)
    python benchmarks/levers.py --only baseline,no_warm              # a subset, to a fresh levers.md/.csv
    python benchmarks/levers.py --only no_warm --merge               # re-run variants into the existing results
    python benchmarks/levers.py --from-csv --conclusions notes.json  # re-render levers.md with conclusions
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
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
def _f(x, fmt="{:.2f}"):
    return fmt.format(x) if isinstance(x, (int, float)) else "–"


def _row(r, base=None):
    if "error" in r:
        return f"| {r['label']} | {r['error']} |" + " |" * 11
    rel = f"{r['wall'] / base['wall']:.2f}×" if base and "wall" in base else "–"
    label = r["label"] + (f" **(budget: stopped after {r['outer']} of {r['planned']} iterations)**"
                          if r.get("budget_stop") else "")
    cert = (f"{r['max_distortion']:.6f} {'✓' if r['certified'] else '✗'}"
            + (f" ({r['flips']} flips)" if r["flips"] else ""))
    return (f"| {label} | {r['wall']:.1f} | {rel} | {r['rewrite']:.2f} | {r['compile']:.2f} | {r['setup']:.2f} | "
            f"{r['solve']:.1f} | {r['reanchor']:.2f} | {r['solver_iterations']} | {r['objective']:.6f} | {cert} | "
            f"{r['handle_err']:.1e} | {r['peak_rss_gib']:.2f} |")


HEAD = ("| variant | wall s | vs baseline | rewrite s | compile s | SCS set-up s | solve s | re-anchor s | "
        "solver its | final ARAP objective | certified max distortion (≤ 2) | handle err | peak RSS GiB |\n"
        + "|---" * 13 + "|")


def report(rows: list[dict], prep_rows: list[dict], runs: list[tuple[str, float]]) -> str:
    by = {r["key"]: r for r in rows}
    base = by.get("baseline")
    out = ["# Performance levers on/off (issue \"Paper-scale performance\", item 2)", "",
           "Problem: bcd(C = 2) + ARAP bend of `bar(22, 5, 5)` (2,016 tets; `bench_core`'s setup), started from "
           "`paper_scale.run_bcd_iter`'s untimed warm-up (AAAP + 2 SINGVAL_ADMM iterations), each variant in a fresh "
           "process, `singval.solve(..., solver=\"SCS\", max_iters=4, tol=0)` unless stated. `solve s` includes the "
           "SCS set-up (factorisation); `wall` is the whole timed span (all stages, incl. the emulated schedule's "
           "map rebuild). Objective: the ARAP energy at the final map (anchors re-projected). The certificate "
           "(numpy SVD of the final differentials, rtol 1e-4, and no flips) decides quality.", "",
           f"Machine: {platform.machine()}, {os.cpu_count()} cores **shared with other benchmark processes running "
           f"at the same time** (load ≈ 4 on 2 cores), Python {platform.python_version()}, "
           f"{_versions()}. SCS's AUTO linear solver is MKL Pardiso here. Timings are single runs: the baseline "
           "was run first and again last to show the noise.", "",
           ] + [f"Command: `{c}` — run time {t / 60:.1f} min (incl. the warm-ups)." for c, t in runs]
    concl = getattr(args_ns, "conclusions", {})
    if concl.get("runs"):
        out.append(concl["runs"])
    if concl:
        out.append("The one-line conclusions were written from these numbers after the runs and added with "
                   "`--from-csv --conclusions FILE` (which re-renders this file from levers.csv).")
    out.append("")
    out += ["Warm-ups (untimed in every variant): " + "; ".join(
        f"{p['size']} ({p['m']} tets) {p['prep_s']:.1f} s, start max distortion {p['start_max_distortion']:.4f}"
        f"{' certified' if p['start_ok'] else ' NOT certified'}" for p in prep_rows), ""]

    def table(title, keys, conclusion):
        out.extend([f"## {title}", "", HEAD])
        for k in keys:
            if k in by:
                out.append(_row(by[k], base))
        out.extend(["", conclusion, ""])

    table("Baseline", ["baseline", "baseline_repeat"], concl.get("baseline", ""))
    table("1. Warm start across re-anchoring iterations", ["baseline", "no_warm"], concl.get("1", ""))
    table("2. Tolerance schedule (emulated: `solve` has no schedule option)",
          ["baseline", "tol_high", "tol_low", "sched_3_1", "sched_3_2"], concl.get("2", ""))
    table("3. SCS settings via `solver_options` (scs 3.3 defaults: scale 0.1, adaptive_scale on, normalize on, "
          "acceleration_lookback 10)",
          ["baseline", "lookback0", "scale10", "noadapt", "scale1_noadapt", "scale10_noadapt",
           "nonormalize"], concl.get("3", ""))

    # lever 4: per-iteration shares
    out.extend(["## 4. Rebuild vs reuse of the anchor-independent parts", "",
                "Measured per iteration of the baseline run (and mean over every SCS 2k variant). The current code "
                "(`anchor_mode=\"constant\"`, `PARAMETER_MODE_MAX_ANCHORS = 0`) re-runs the rewrite and the full "
                "CVXPY compile every iteration with the anchors as constants; rewrite + compile is what reusing the "
                "anchor-independent parts could save at most (a reuse would still have to refill the anchor-"
                "dependent entries). A reuse of only the anchor-independent parts is not switchable from the public "
                "API (no option keeps the compiled structure and refills the anchor columns); the only reuse offered "
                "is `anchor_mode=\"parameter\"` (DPP), measured below.", "",
                "| run | iteration | rewrite s | compile s | SCS set-up s | solve s (incl. set-up) | re-anchor s | "
                "rewrite+compile share of the iteration |", "|---|---|---|---|---|---|---|---|"])
    shares = _iteration_shares(by, out)
    if shares:
        a = np.array(shares)
        out.append(f"| all {len(a)} SCS 2k iterations | mean | – | {a[:, 0].mean():.2f} (rewrite+compile) | – | – "
                   "| – | "
                   f"{100 * a[:, 2].mean():.1f}% (min {100 * a[:, 2].min():.1f}%, max {100 * a[:, 2].max():.1f}%) |")
    out.extend(["", "The reuse the API offers, `anchor_mode=\"parameter\"` (594 tets, CLARABEL, 2 iterations; "
                "compare the constant-anchor CLARABEL 594-tet row in section 5):", "",
                "| variant | result |", "|---|---|"])
    for k in ("param_1k",):
        r = by.get(k)
        if r is not None:
            res = r.get("error") or (f"wall {r['wall']:.1f} s, compile {r['compile']:.2f} s, solve {r['solve']:.2f} s, "
                                     f"objective {r['objective']:.6f}")
            out.append(f"| {r['label']} | {res} |")
    out.extend(["", concl.get("4", ""), ""])

    # lever 5
    out.extend(["## 5. Clarabel vs SCS crossover (`max_iters=2`, tolerance default)", "",
                "| tets | solver | wall s | s / iteration | rewrite s | compile s | solve s | solver its | "
                "final ARAP objective | certified max distortion | peak RSS GiB |", "|---" * 11 + "|"])
    out.extend(_crossover_rows(by))
    out.extend(["", concl.get("5", ""), ""])
    out.extend(["## eqc lever", "", "Skipped: eqc runs are too long for this machine now (brief).", ""])
    return "\n".join(out)


def _iteration_shares(by: dict, out: list[str]) -> list[tuple[float, float, float]]:
    """(rewrite+compile, iteration, share) of every SCS 2k iteration; the baseline's rows appended to ``out``."""
    shares = []
    for k, r in by.items():
        if "iterations" not in r or r["size"] != "2k" or r["solver"] != "SCS":
            continue
        for it in r["iterations"]:
            t = it["rewrite_time"] + it["compile_time"] + it["solve_time"] + it["reanchor_time"]
            sh = (it["rewrite_time"] + it["compile_time"]) / t
            shares.append((it["rewrite_time"] + it["compile_time"], t, sh))
            if k == "baseline":
                out.append(f"| baseline | {it['index']} | {it['rewrite_time']:.2f} | {it['compile_time']:.2f} | "
                           f"{it['setup_time'] or 0:.2f} | {it['solve_time']:.2f} | {it['reanchor_time']:.3f} | "
                           f"{100 * sh:.1f}% |")
    return shares


def _crossover_rows(by: dict) -> list[str]:
    """Lever 5's table rows: CLARABEL and SCS per size."""
    out = []
    for size in SIZES:
        for solver in ("CLARABEL", "SCS"):
            r = by.get(f"x_{size}_{solver}")
            if r is None:
                continue
            if "error" in r:
                out.append(f"| {size} | {solver} | {r['error']} |" + " |" * 8)
                continue
            out.append(f"| {r['m']} | {solver} | {r['wall']:.1f} | {r['wall'] / max(1, r['outer']):.1f} | "
                       f"{r['rewrite']:.2f} | {r['compile']:.2f} | {r['solve']:.1f} | {r['solver_iterations']} | "
                       f"{r['objective']:.6f} | {r['max_distortion']:.6f} {'✓' if r['certified'] else '✗'} | "
                       f"{r['peak_rss_gib']:.2f} |")
    return out


args_ns = argparse.Namespace()


def _num(v: str):
    if v in ("", "None"):
        return None
    if v in ("True", "False"):
        return v == "True"
    for t in (int, float):
        try:
            return t(v)
        except ValueError:
            pass
    return v


def _load_csv(path: Path):
    """Rows of a finished run back from its CSV (summaries with their per-iteration records)."""
    with open(path) as f:
        raw = [{k: _num(v) if k not in ("label", "key", "iteration", "size") else v for k, v in r.items()}
               for r in csv.DictReader(f)]
    rows, prep_rows, runs = [], [], []
    for r in raw:
        if r["iteration"] == "prep":
            prep_rows.append(json.loads(r["label"]))
        elif r["iteration"] == "run":
            runs.append((r["label"], r["wall"]))
        elif r["iteration"] == "all":
            d = {k: v for k, v in r.items() if v is not None and k != "iteration"}
            if "wall" in d:
                d["iterations"] = []
            rows.append(d)
    by = {r["key"]: r for r in rows}
    for r in raw:
        if r["iteration"] not in ("prep", "run", "all") and r["key"] in by:
            stage, index = r["iteration"].split(".")
            by[r["key"]]["iterations"].append(dict(
                stage=int(stage), index=int(index), tolerance=r["tolerance"], phase=r["phase"],
                rewrite_time=r["rewrite"], compile_time=r["compile"], setup_time=r["setup"], solve_time=r["solve"],
                reanchor_time=r["reanchor"], solver_iterations=r["solver_iterations"], objective=r["objective"],
                status=r["solver_statuses"]))
    return rows, prep_rows, runs


def _versions() -> str:
    try:
        import clarabel
        import cvxpy
        import scs

        return f"cvxpy {cvxpy.__version__}, scs {scs.__version__}, clarabel {clarabel.__version__}"
    except Exception:  # pragma: no cover
        return ""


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
    r = json.loads(p.stdout.strip().splitlines()[-1])
    print(f"    wall {r['wall']:.1f} s, {r['solver_iterations']} solver its, obj {r['objective']:.6f}, "
          f"max dist {r['max_distortion']:.6f} {'ok' if r['certified'] else 'NOT certified'}",
          file=sys.stderr, flush=True)
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", help="comma-separated variant keys (default: all)")
    ap.add_argument("--budget", type=float, default=90.0,
                    help="seconds per variant after which no further outer iteration is started")
    ap.add_argument("--timeout", type=float, default=240.0, help="hard limit per variant (kills the worker)")
    ap.add_argument("--out", default=str(HERE / "results" / "levers"))
    ap.add_argument("--conclusions", help="JSON file {section: text} appended under each table (from a finished run)")
    ap.add_argument("--from-csv", action="store_true", help="re-render the .md from the saved .csv, no runs")
    ap.add_argument("--merge", action="store_true",
                    help="with --only: replace those variants in the existing .csv/.md and keep the others")
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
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
    if args.conclusions:
        args_ns.conclusions = json.loads(Path(args.conclusions).read_text())
    if args.from_csv:
        rows, prep_rows, runs = _load_csv(out.with_suffix(".csv"))
        out.with_suffix(".md").write_text(report(rows, prep_rows, runs) + "\n")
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
            prep_rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
        for k in keys:
            rows.append(_run_worker(k, args, tmp))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    total = time.perf_counter() - t_all
    out.parent.mkdir(parents=True, exist_ok=True)
    runs = [(cmdline, total)]
    if args.merge:  # replace these variants' rows in the existing results, keep the others
        old_rows, old_prep, old_runs = _load_csv(out.with_suffix(".csv"))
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
    with open(out.with_suffix(".csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(flat)
    text = report(rows, prep_rows, runs)
    out.with_suffix(".md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
