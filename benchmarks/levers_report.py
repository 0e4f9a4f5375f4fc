"""``levers.md`` from the rows of ``benchmarks/levers.py`` (or back from its ``levers.csv``): the report half
of that benchmark, so ``levers.py --from-csv`` re-renders the tables without running anything."""

from __future__ import annotations

import csv
import json
import os
import platform
from collections.abc import Sequence
from pathlib import Path

import numpy as np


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


def report(rows: list[dict], prep_rows: list[dict], runs: list[tuple[str, float]], sizes: Sequence[str],
           conclusions: dict[str, str] | None = None) -> str:
    """``levers.md``: the tables of every lever from the runs' rows, with ``conclusions`` (section -> text)."""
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
    concl = conclusions or {}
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
    out.extend(_crossover_rows(by, sizes))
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


def _crossover_rows(by: dict, sizes: Sequence[str]) -> list[str]:
    """Lever 5's table rows: CLARABEL and SCS per size."""
    out = []
    for size in sizes:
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


def load_csv(path: Path):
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
