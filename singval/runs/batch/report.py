"""``singval report``: a Markdown and an HTML report of a results database.

Contents: per-solver success rate and shifted geometric mean of the time (shift 10 s) over the
problems every solver solved (status ``certified``), relative objective gaps to the best solved
objective per problem, plots (time per problem size per solver on log axes, Dolan–Moré performance
profile, distribution of the distortion), and a table of every run with relative links to its
folder and ``render.png``.

Both documents are rendered from one list of blocks (no Markdown library needed); the plots are
matplotlib PNGs (Agg, no pyplot state) next to them.
"""

from __future__ import annotations

import html
import math
import os
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from singval.runs.batch.stats import (
    SOLVED,
    latest_rows,
    objective_gaps,
    performance_profile,
    shifted_geometric_mean,
    solver_label,
    table_by_problem,
)
from singval.viz.figure import new_figure, save_png

__all__ = ["Link", "report_blocks", "write_report"]


@dataclass(frozen=True)
class Link:
    """A link (or an image when ``image``) in a table cell or paragraph."""

    text: str
    href: str
    image: bool = False


# ------------------------------------------------------------------------------------------ helpers


def _f(v: Any, spec: str = ".4g") -> str:
    if v is None:
        return "–"
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    return format(x, spec) if math.isfinite(x) else "–"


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


def _colours(solvers: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {s: cmap(i % 10) for i, s in enumerate(solvers)}


# -------------------------------------------------------------------------------------------- plots


def plot_time_vs_size(rows: Sequence[dict], solvers: Sequence[str], with_preset: bool, path: Path) -> Path:
    """Total time vs number of elements per solver (log-log): filled markers solved, hollow not;
    a line through the median solved time per size."""
    fig = new_figure(7.5, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    col = _colours(solvers)
    for i, s in enumerate(solvers):
        dodge = 1.04 ** (i - (len(solvers) - 1) / 2)  # solvers side by side at equal sizes
        mine = [r for r in rows if solver_label(r, with_preset) == s and r.get("n_elements")
                and r.get("total_time") is not None and float(r["total_time"]) > 0]
        ok = [r for r in mine if r.get("status") == SOLVED]
        bad = [r for r in mine if r.get("status") != SOLVED]
        if ok:
            ax.scatter([r["n_elements"] * dodge for r in ok], [r["total_time"] for r in ok], color=col[s], s=28,
                       alpha=0.8, label=f"{s} (solved)")
            sizes = sorted({int(r["n_elements"]) for r in ok})
            med = [float(np.median([r["total_time"] for r in ok if int(r["n_elements"]) == n])) for n in sizes]
            ax.plot([n * dodge for n in sizes], med, color=col[s], lw=1.2, marker="_", ms=14,
                    label=f"{s} median (solved)")
        if bad:
            ax.scatter([r["n_elements"] * dodge for r in bad], [r["total_time"] for r in bad], facecolors="none",
                       edgecolors=[col[s]], s=34, label=f"{s} (not certified)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("elements (tets / triangles)")
    ax.set_ylabel("total time of the run [s]")
    ax.set_title("Time per problem size")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, path)
    return path


def plot_performance_profile(by_problem: dict, solvers: Sequence[str], path: Path) -> Path:
    """Dolan–Moré profile: fraction of problems each solver solves within a factor τ of the fastest."""
    ratios, tau_max = performance_profile(by_problem, solvers)
    n = len(by_problem)
    fig = new_figure(7.5, 4.6)
    ax = fig.add_subplot(1, 1, 1)
    col = _colours(solvers)
    hi = max(2.0, tau_max * 1.25)
    for s in solvers:
        r = ratios[s]
        fin = r[np.isfinite(r)]
        xs = np.concatenate([[1.0], np.unique(fin), [hi]])
        ys = np.array([np.mean(r <= x * (1 + 1e-12)) if n else 0.0 for x in xs])
        ax.step(xs, ys, where="post", color=col[s], lw=1.8, label=f"{s} ({fin.size}/{n} solved)")
    ax.set_xscale("log", base=2)
    ax.set_xlim(1.0, hi)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("τ: time within a factor τ of the fastest solver (log₂)")
    ax.set_ylabel("fraction of problems solved")
    ax.set_title(f"Performance profile (Dolan–Moré), {n} problem(s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save_png(fig, path)
    return path


def _violins(ax: Any, data: list[list[float]], labels: list[str], solvers: Sequence[str],
             col: dict[str, Any]) -> None:
    """One violin per solver with data, in its colour; log scale when the values span over a decade."""
    pos = [solvers.index(s) + 1 for s in labels]
    parts = ax.violinplot(data, positions=pos, showmedians=True, showextrema=True)
    for body, s in zip(parts["bodies"], labels, strict=False):
        body.set_facecolor(col[s])
        body.set_alpha(0.5)
    for k in ("cmedians", "cmins", "cmaxes", "cbars"):
        if k in parts:
            parts[k].set_color("#333333")
    lo, hi = min(min(d) for d in data), max(max(d) for d in data)
    if hi > 10 * max(lo, 1e-12):
        ax.set_yscale("log")


def _scatter_max_distortion(ax: Any, rows: Sequence[dict], solvers: Sequence[str], with_preset: bool,
                            any_bound: bool, col: dict[str, Any]) -> None:
    """Each run's max distortion (over its bound when there are bounds), jittered; hollow when not solved."""
    rng = np.random.default_rng(0)  # fixed jitter: the same picture every time
    for i, s in enumerate(solvers):
        mine = [r for r in rows if solver_label(r, with_preset) == s and r.get("max_distortion") is not None]
        if not mine:
            continue
        y = np.asarray([float(r["max_distortion"]) / float(r["distortion_bound"])
                        if any_bound and r.get("distortion_bound") else float(r["max_distortion"]) for r in mine])
        x = i + 1 + rng.uniform(-0.15, 0.15, len(y))
        ok = np.array([r.get("status") == SOLVED for r in mine])
        ax.scatter(x[ok], y[ok], color=col[s], s=24, alpha=0.8)
        ax.scatter(x[~ok], y[~ok], facecolors="none", edgecolors=[col[s]], s=30)


def plot_distortion(rows: Sequence[dict], solvers: Sequence[str], with_preset: bool, path: Path) -> Path:
    """Left: per-element distortion σmax/σmin of the solved runs per solver (each run's 0..100
    percentiles, pooled). Right: max distortion of each run, divided by its bound when it has one."""
    fig = new_figure(10.0, 4.6)
    ax1 = fig.add_subplot(1, 2, 1)
    ax2 = fig.add_subplot(1, 2, 2)
    col = _colours(solvers)
    # with bounds (bcd k, bi/bsi k², final eqc k) every run is shown relative to its own bound
    any_bound = any(r.get("distortion_bound") for r in rows)

    def scale(r: dict) -> float:
        return float(r["distortion_bound"]) if any_bound and r.get("distortion_bound") else 1.0

    data, labels = [], []
    for s in solvers:
        vals = [v / scale(r) for r in rows if solver_label(r, with_preset) == s and r.get("status") == SOLVED
                for v in (r.get("distortion_percentiles") or []) if v is not None and math.isfinite(v)]
        if vals:
            data.append(vals)
            labels.append(s)
    if data:
        _violins(ax1, data, labels, solvers, col)
    else:
        ax1.text(0.5, 0.5, "no per-element distortion recorded", ha="center", va="center", transform=ax1.transAxes)
    ax1.set_xticks(range(1, len(solvers) + 1), list(solvers), rotation=20, fontsize=8)
    ax1.set_xlim(0.4, len(solvers) + 0.6)
    if any_bound:
        ax1.axhline(1.0, color="k", lw=0.8, ls="--")
    ax1.set_ylabel("element distortion σmax/σmin" + (" / bound" if any_bound else ""))
    ax1.set_title("Per-element distortion (solved runs, 0–100th percentiles)", fontsize=10)
    ax1.grid(True, axis="y", alpha=0.3)
    _scatter_max_distortion(ax2, rows, solvers, with_preset, any_bound, col)
    ax2.set_xticks(range(1, len(solvers) + 1), list(solvers), rotation=20, fontsize=8)
    ax2.set_xlim(0.4, len(solvers) + 0.6)
    if any_bound:
        ax2.axhline(1.0, color="k", lw=0.8, ls="--")
        ax2.set_ylabel("max distortion / bound (1 = at the bound)")
    else:
        ax2.set_ylabel("max distortion")
    ax2.set_title("Max distortion per run (hollow: not certified)", fontsize=10)
    ax2.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    save_png(fig, path)
    return path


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


# ---------------------------------------------------------------------------------------- renderers


def _md_cell(c: Any) -> str:
    if isinstance(c, Link):
        return f"[{c.text}]({c.href})"
    return str(c).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: Sequence[tuple]) -> str:
    out: list[str] = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "img":
            out.append(f"![{b[1]}]({b[2]})")
        elif kind == "ul":
            out.extend(f"- {it}" for it in b[1])
        elif kind == "table":
            hdr, rows = b[1], b[2]
            out.append("| " + " | ".join(_md_cell(h) for h in hdr) + " |")
            out.append("|" + "|".join("---" for _ in hdr) + "|")
            out.extend("| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows)
        out.append("")
    return "\n".join(out)


def _inline(text: str) -> str:
    """Escape, then `code` and *emphasis* (the only inline Markdown the report uses)."""
    import re

    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*([^*]+)\*", r"<em>\1</em>", t)


def _html_cell(c: Any) -> str:
    if isinstance(c, Link):
        href = html.escape(c.href, quote=True)
        if c.image:
            return f'<a href="{href}"><img src="{href}" alt="{html.escape(c.text)}" class="thumb"></a>'
        return f'<a href="{href}">{html.escape(c.text)}</a>'
    return _inline(str(c))


_CSS = """body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #ccc;padding:3px 7px;
text-align:right}th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}img{max-width:100%}
img.thumb{max-width:120px;max-height:80px}code{background:#f3f3f3;padding:0 3px}"""


def to_html(blocks: Sequence[tuple], title: str) -> str:
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{html.escape(title)}</title>",
           f"<style>{_CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{b[1]}>{_inline(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{_inline(b[1])}</p>")
        elif kind == "img":
            src = html.escape(b[2], quote=True)
            out.append(f'<p><img src="{src}" alt="{html.escape(b[1])}"></p>')
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{_inline(it)}</li>" for it in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{_html_cell(h)}</th>" for h in b[1])
            out.append("<table><thead><tr>" + head + "</tr></thead><tbody>")
            out.extend("<tr>" + "".join(f"<td>{_html_cell(c)}</td>" for c in r) + "</tr>" for r in b[2])
            out.append("</tbody></table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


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
