"""Where SINGVAL_ADMM should hand phase-I to Clarabel: phase-I time per regional problem against its size.

The parameterisation's local repair (:func:`singval.apps.parameterization.repair.repair`) solves many
small phase-I problems. With ``solver="SINGVAL_ADMM"`` and ``phase1_solver="auto"`` a region of fewer than
``phase1_min_elements`` tets (:data:`singval.solvers.admm.backend.PHASE1_ADMM_MIN_ELEMENTS`) goes to Clarabel.
This runs the same repair (same model, k, rings) twice in one process, the main steps on the ADMM both times,
phase-I on Clarabel (``phase1_min_elements`` above every region) and on the ADMM (``0``), records every
regional solve's phase-I time beside its region's size, and tabulates both per size bucket. Each repair's
result is certified by SVD (max σmax/σmin, flips); the 1-minute load is printed beside each figure.

    python benchmarks/phase1_crossover.py --models frog-brain,frog-lung --rings 1,2

Writes ``results/phase1_crossover.md`` and ``.csv`` (one row per regional problem).
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from csvrows import error_lines, md_row  # noqa: E402
from table1 import MODELS, load, names, repair_parser  # noqa: E402

from singval.apps.parameterization import prepare  # noqa: E402
from singval.apps.parameterization.repair import repair  # noqa: E402
from singval.errors import SingvalError  # noqa: E402
from singval.mesh import element_differentials  # noqa: E402
from singval.solvers.admm.backend import PHASE1_ADMM_MIN_ELEMENTS  # noqa: E402

#: variant -> SINGVAL_ADMM session options of the repair (the main steps on the ADMM in both)
VARIANTS = {"clarabel": {"phase1_min_elements": 10**9}, "admm": {"phase1_min_elements": 0}}
BUCKETS = (0, 250, 500, 1000, 2000, 4000, 10**9)
COLUMNS = ["model", "k", "rings", "variant", "region", "bound", "region_tets", "phase1_solves", "phase1_s",
           "main_s", "load"]


def regions(rows: list[dict]) -> list[dict]:
    """Per regional problem: its size, phase-I solves and seconds (solve + compile), main-step seconds."""
    out: dict[int, dict] = {}
    for r in rows:
        reg = out.setdefault(r["region"], {"region": r["region"], "bound": r["bound"], "region_tets": r["region_tets"],
                                           "phase1_solves": 0, "phase1_s": 0.0, "main_s": 0.0})
        t = float(r.get("solve_time") or 0.0) + float(r.get("compile_time") or 0.0) + float(r.get("rewrite_time")
                                                                                             or 0.0)
        if r.get("solve_phase") == "phase1":
            reg["phase1_solves"] += 1
            reg["phase1_s"] += t
        else:
            reg["main_s"] += t
    return list(out.values())


def run(name: str, k: float, rings: int, variant: str, prep) -> tuple[dict, list[dict]]:
    verts, axes, vals = prep.boundary.constraints()
    rows: list[dict] = []
    ld = load()
    t0 = time.perf_counter()
    summary = {"model": name, "k": k, "rings": rings, "variant": variant, "load_start": ld}
    try:
        U, info = repair(prep.V, prep.T, prep.U_harmonic, k, (verts, axes, vals), solver="SINGVAL_ADMM", rings=rings,
                         solver_options=VARIANTS[variant], progress=rows.append)
    except SingvalError as exc:
        summary.update(status=type(exc).__name__, error=str(exc)[:200], time_s=time.perf_counter() - t0)
    else:
        A = element_differentials(prep.V, prep.T, U)
        s = np.linalg.svd(A, compute_uv=False)
        summary.update(status="ok", time_s=time.perf_counter() - t0, max_distortion=float(np.max(s[:, 0] / s[:, -1])),
                       flips=int(np.sum(np.linalg.det(A) <= 0)), phase1_time_s=info["time"])
    summary["load_end"] = load()
    regs = [dict(model=name, k=k, rings=rings, variant=variant, load=ld, **g) for g in regions(rows)]
    return summary, regs


def _bucket(n: int) -> str:
    for lo, hi in zip(BUCKETS[:-1], BUCKETS[1:], strict=True):
        if lo <= n < hi:
            return f"{lo}–{hi - 1}" if hi < 10**9 else f">= {lo}"
    return "?"


def markdown(summaries: list[dict], regs: list[dict], argv: list[str]) -> str:
    lines = ["# Phase-I crossover: Clarabel vs SINGVAL_ADMM's phase-I per regional problem", "",
             f"Command: `python benchmarks/{Path(__file__).name} {' '.join(argv)}`. Same repair run twice per model, "
             "main steps on SINGVAL_ADMM both times, phase-I on Clarabel or on the ADMM. Phase-I time = rewrite + "
             f"compile + solve of the phase-I solves of each regional problem. Current rule: regions under "
             f"{PHASE1_ADMM_MIN_ELEMENTS:,} tets go to Clarabel.", "",
             "## Whole repairs (certified by SVD)", "",
             "| model | k | rings | variant | status | repair (s) | max σmax/σmin | flips | load |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        md = f"{s['max_distortion']:.4f}" if "max_distortion" in s else ""
        lines.append(f"| {s['model']} | {s['k']} | {s['rings']} | {s['variant']} | {s['status']} | "
                     f"{s['time_s']:.1f} | {md} | {s.get('flips', '')} | {s['load_start']}–{s['load_end']} |")
    lines += ["", "## Phase-I seconds per regional problem, by region size", "",
              "| region tets | regions (Clarabel / ADMM) | median phase-I s, Clarabel | median phase-I s, ADMM | "
              "Clarabel / ADMM (medians) | regions where Clarabel was faster than the ADMM's median |",
              "|---|---|---|---|---|---|"]
    for lo, hi in zip(BUCKETS[:-1], BUCKETS[1:], strict=True):
        c = [r["phase1_s"] for r in regs if r["variant"] == "clarabel" and lo <= r["region_tets"] < hi
             and r["phase1_solves"]]
        a = [r["phase1_s"] for r in regs if r["variant"] == "admm" and lo <= r["region_tets"] < hi
             and r["phase1_solves"]]
        if not c and not a:
            continue
        mc = float(np.median(c)) if c else float("nan")
        ma = float(np.median(a)) if a else float("nan")
        faster = sum(1 for t in c if a and t < ma)
        lines.append(f"| {_bucket(lo)} | {len(c)} / {len(a)} | {mc:.3f} | {ma:.3f} | {mc / ma:.1f}× | "
                     f"{faster} of {len(c)} |")
    lines += ["", "## Every regional problem", "",
              "| model | rings | variant | region | bound | tets | phase-I solves | phase-I s | main s | load |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in regs:
        lines.append(md_row(r["model"], r["rings"], r["variant"], r["region"], f"{float(r['bound']):.4g}",
                            r["region_tets"], r["phase1_solves"], f"{r['phase1_s']:.3f}", f"{r['main_s']:.3f}",
                            r["load"]))
    lines += error_lines(summaries, "{model} / rings {rings} / {variant}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = repair_parser(__doc__, "frog-brain", VARIANTS, "phase1_crossover")
    ap.add_argument("--rings", default="2", help="comma-separated vertex rings of the repair's regions")
    ns = ap.parse_args(argv)
    out = Path(ns.out)
    summaries: list[dict] = []
    regs: list[dict] = []
    for m in names(ns.models):
        args = dict(MODELS[m])
        k = ns.k or args.pop("k")
        args.pop("k", None)
        prep = prepare(args.pop("source"), name=m, **args)
        for rings in [int(x) for x in ns.rings.split(",")]:
            for v in names(ns.variants):
                summary, rr = run(m, k, rings, v, prep)
                print(summary, flush=True)
                summaries.append(summary)
                regs += rr
                with open(out.with_suffix(".csv"), "w", newline="") as fh:
                    w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
                    w.writeheader()
                    w.writerows(regs)
                out.with_suffix(".md").write_text(markdown(summaries, regs, argv))
    print(out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
