"""``singval report``: a Markdown and an HTML report of a results database.

Contents: per-solver success rate and shifted geometric mean of the time (shift 10 s) over the
problems every solver solved (status ``certified``), relative objective gaps to the best solved
objective per problem, plots (time per problem size per solver on log axes, Dolan–Moré performance
profile, distribution of the distortion), and a table of every run with relative links to its
folder and ``render.png``.

Both documents are rendered from one list of blocks (no Markdown library needed); the plots are
matplotlib PNGs (Agg, no pyplot state) next to them. The figures are drawn by
:mod:`~singval.runs.batch.report_plots`, the Markdown and HTML by :mod:`~singval.runs.batch.report_markup`.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from singval.runs.batch.cells import number_text as _f
from singval.runs.batch.report_markup import Link, to_html, to_markdown
from singval.runs.batch.report_plots import plot_distortion, plot_performance_profile, plot_time_vs_size
from singval.runs.batch.stats import (
    SOLVED,
    latest_rows,
    objective_gaps,
    shifted_geometric_mean,
    solver_label,
    table_by_problem,
)

__all__ = ["Link", "report_blocks", "write_report"]


# ------------------------------------------------------------------------------------------ helpers


def _pct(a: int, b: int) -> str:
    return f"{100.0 * a / b:.0f}% ({a}/{b})" if b else "–"


def _problem_name(r: dict) -> str:
    sw = r.get("sweep") or {}
    tag = ", ".join(f"{k}={v}" for k, v in sw.items()) if isinstance(sw, dict) else ""
    return f"{r.get('name')}" + (f" [{tag}]" if tag else "")


def _rel(path: str | None, out: Path) -> str | None:
    if not path:
        return None
    try:
        return Path(os.path.relpath(Path(path).absolute(), out.absolute())).as_posix()
    except ValueError:  # another drive
        return Path(path).absolute().as_uri()


# ------------------------------------------------------------------------------------------- blocks


def report_blocks(rows: Sequence[dict], out: Path, *, shift: float = 10.0, title: str | None = None,
                  source: str | None = None, batches: Sequence[dict] | None = None) -> tuple[list[tuple], dict]:
    """The report as blocks ``("h", level, text)``, ``("p", text)``, ``("table", headers, rows)``,
    ``("img", alt, src)``, ``("ul", items)``, and the numbers behind it (a dict)."""
    out = Path(out)
    rows = latest_rows(rows)
    with_preset = len({r.get("preset") for r in rows}) > 1
    solvers = sorted({solver_label(r, with_preset) for r in rows})
    by_problem = table_by_problem(rows, with_preset)
    gaps = objective_gaps(by_problem)
    common = [p for p, runs in by_problem.items()
              if all(s in runs and runs[s].get("status") == SOLVED for s in solvers)]
    names = {p: _problem_name(next(iter(runs.values()))) for p, runs in by_problem.items()}
    stats: dict[str, dict] = {}
    for s in solvers:
        mine = [r for r in rows if solver_label(r, with_preset) == s]
        solved = [r for r in mine if r.get("status") == SOLVED]
        t_common = [float(by_problem[p][s]["total_time"]) for p in common]
        g = [gap for p in by_problem if (gap := gaps[p].get(s)) is not None]
        stats[s] = {"runs": len(mine), "solved": len(solved), "success": len(solved) / len(mine) if mine else None,
                    "statuses": dict(Counter(str(r.get("status")) for r in mine)),
                    "sgm_time": shifted_geometric_mean(t_common, shift) if t_common else None,
                    "median_gap": float(np.median(g)) if g else None, "max_gap": float(max(g)) if g else None,
                    "version": sorted({str(r.get("solver_version")) for r in mine if r.get("solver_version")})}
    best_sgm = min((v["sgm_time"] for v in stats.values() if v["sgm_time"] is not None), default=None)

    blocks: list[tuple] = [("h", 1, title or "singval solver comparison")]
    when = time.strftime("%Y-%m-%d %H:%M")
    blocks.append(("p", f"{len(rows)} run(s) of {len(by_problem)} problem(s) × {len(solvers)} solver setting(s), from "
                        f"`{source or 'results'}`, generated {when}. A run is *solved* when its status is "
                        "`certified` (the SVD certificate of the final positions holds). Times are each run's total "
                        "wall time (`total_time`, the re-anchoring loop with every convex solve)."))
    blocks.append(("h", 2, "Solvers"))
    hdr = ["solver", "version", "success rate", f"shifted geo. mean time (shift {shift:g} s)", "relative to best",
           "median objective gap", "max objective gap", "statuses"]
    trs: list[list[Any]] = []
    for s in solvers:
        v = stats[s]
        rel = v["sgm_time"] / best_sgm if v["sgm_time"] is not None and best_sgm else None
        trs.append([s, ", ".join(v["version"]) or "–", _pct(v["solved"], v["runs"]), _f(v["sgm_time"], ".3f") + " s"
                    if v["sgm_time"] is not None else "–", _f(rel, ".2f"), _f(v["median_gap"], ".2e"),
                    _f(v["max_gap"], ".2e"), ", ".join(f"{k} {n}" for k, n in sorted(v["statuses"].items()))])
    blocks.append(("table", hdr, trs))
    blocks.append(("p", f"The shifted geometric mean is over the {len(common)} problem(s) every solver solved "
                        f"(of {len(by_problem)}); \"relative to best\" divides by the fastest solver's. Objective gap: "
                        "(objective − best solved objective of the problem) / |best|, over the solved runs."))
    blocks.append(("h", 2, "Plots"))
    blocks.append(("img", "time per problem size", "time_vs_size.png"))
    blocks.append(("img", "performance profile", "performance_profile.png"))
    blocks.append(("img", "distortion distributions", "distortion.png"))

    blocks.append(("h", 2, "Objective gap to the best per problem"))
    hdr = ["problem", "elements", "best objective"] + solvers
    trs = []
    for p in sorted(by_problem, key=lambda p: names[p]):
        runs = by_problem[p]
        objectives = [float(r["objective"]) for r in runs.values() if r.get("status") == SOLVED
                      and r.get("objective") is not None]
        n_el = next((r.get("n_elements") for r in runs.values() if r.get("n_elements")), None)
        cells = []
        for s in solvers:
            if s not in runs:
                cells.append("not run")
            elif gaps[p].get(s) is not None:
                cells.append("best" if gaps[p][s] == 0 else _f(gaps[p][s], ".2e"))
            else:
                cells.append(str(runs[s].get("status")))
        trs.append([names[p], _f(n_el, ".0f"), _f(min(objectives) if objectives else None, ".8g"), *cells])
    blocks.append(("table", hdr, trs))

    blocks.append(("h", 2, "Runs"))
    hdr = ["problem", "solver", "status", "objective", "max distortion", "bound", "flips", "iters", "compile s",
           "solve s", "total s", "folder", "render"]
    trs = []
    for r in sorted(rows, key=lambda r: (names[str(r.get("problem_key"))], solver_label(r, with_preset))):
        folder = _rel(r.get("output_path"), out)
        render = _rel(r.get("render_path"), out)
        trs.append([names[str(r.get("problem_key"))], solver_label(r, with_preset), str(r.get("status")),
                    _f(r.get("objective"), ".8g"), _f(r.get("max_distortion"), ".5g"),
                    _f(r.get("distortion_bound"), ".4g"), _f(r.get("flips"), ".0f"), _f(r.get("iterations"), ".0f"),
                    _f(r.get("compile_time"), ".2f"), _f(r.get("solve_time"), ".2f"), _f(r.get("total_time"), ".2f"),
                    Link("folder", folder) if folder else "–",
                    Link("render.png", render, image=True) if render else "–"])
    blocks.append(("table", hdr, trs))
    failures = [r for r in rows if r.get("error") and r.get("status") != SOLVED]
    if failures:
        blocks.append(("h", 2, "Failures"))
        blocks.append(("ul", [f"{_problem_name(r)} / {solver_label(r, with_preset)}: {r.get('status')}: "
                              f"{str(r.get('error')).splitlines()[0][:300]}" for r in failures]))
    if batches:
        blocks.append(("h", 2, "Batches"))
        hdr = ["batch", "started", "status", "executor", "workers", "planned", "skipped", "ran", "failed", "wall s"]
        blocks.append(("table", hdr, [[str(b.get("batch_id")), str(b.get("started")), str(b.get("status")),
                                       str(b.get("executor")), str(b.get("workers")), str(b.get("planned")),
                                       str(b.get("skipped")), str(b.get("ran")), str(b.get("failed")),
                                       _f(b.get("wall_time"), ".1f")] for b in batches]))
    numbers = {"solvers": stats, "common_problems": len(common), "problems": len(by_problem), "runs": len(rows),
               "with_preset": with_preset, "solver_labels": solvers}
    return blocks, numbers


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_report(rows: Sequence[dict], out: str | os.PathLike, *, shift: float = 10.0, title: str | None = None,
                 source: str | None = None, batches: Sequence[dict] | None = None) -> dict[str, Any]:
    """Write ``report.md``, ``report.html`` and the plots into ``out``.

    Parameters
    ----------
    rows : decoded store rows (:meth:`ResultStore.rows`)
    out : folder (created)
    shift : float
        Shift of the shifted geometric mean, seconds.

    Returns
    -------
    dict
        ``markdown``, ``html``, ``plots`` (paths) and ``numbers`` (the statistics).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    blocks, numbers = report_blocks(rows, out, shift=shift, title=title, source=source, batches=batches)
    latest = latest_rows(rows)
    with_preset, solvers = numbers["with_preset"], numbers["solver_labels"]
    plots = [plot_time_vs_size(latest, solvers, with_preset, out / "time_vs_size.png"),
             plot_performance_profile(table_by_problem(latest, with_preset), solvers, out / "performance_profile.png"),
             plot_distortion(latest, solvers, with_preset, out / "distortion.png")]
    md, page = out / "report.md", out / "report.html"
    _atomic_text(md, to_markdown(blocks))
    _atomic_text(page, to_html(blocks, title or "singval solver comparison"))
    return {"markdown": md, "html": page, "plots": plots, "numbers": numbers}
