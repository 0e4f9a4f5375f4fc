"""The plots of ``singval report`` (matplotlib PNGs, Agg, no pyplot state): time per problem size per solver
on log axes, the Dolan–Moré performance profile, and the distribution of the distortion."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from singval.runs.batch.stats import SOLVED, performance_profile, solver_label
from singval.viz.figure import new_figure, save_png

__all__ = ["plot_distortion", "plot_performance_profile", "plot_time_vs_size"]


def _colours(solvers: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return {s: cmap(i % 10) for i, s in enumerate(solvers)}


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
