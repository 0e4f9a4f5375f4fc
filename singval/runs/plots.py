"""Run plots (matplotlib, no pyplot state): convergence per solve and the distortion histogram."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from singval.viz.figure import new_figure, save_png

__all__ = ["plot_convergence", "plot_distortion_hist"]

_PHASE_COLOURS = {"init-aaap": "#8c564b", "init-arap": "#9467bd", "start": "#7f7f7f", "phase1": "#d62728",
                  "main": "#1f77b4"}


def _num(v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return np.nan
    return x


def _plain_log_labels(ax) -> None:
    """Readable numbers on a log axis that spans less than a couple of decades."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    lo, hi = ax.get_ylim()
    fmt = FuncFormatter(lambda v, _: f"{v:.3g}")
    ax.yaxis.set_major_formatter(fmt)
    if lo > 0 and hi / lo < 100:
        ax.yaxis.set_minor_locator(LogLocator(subs=(1.0, 1.5, 2.0, 3.0, 5.0, 7.0)))
        ax.yaxis.set_minor_formatter(fmt)
    else:
        ax.yaxis.set_minor_formatter(NullFormatter())


def plot_convergence(rows: Sequence[dict], path: str | os.PathLike, *, title: str = "",
                     bound: float | None = None) -> Path:
    """Objective and certified max distortion per solve, phases marked (and ``k`` per eqc step).

    Parameters
    ----------
    rows : sequence of dict
        Progress rows (``phase``, ``objective``, ``max_distortion``, optionally ``k``).
    path : path
        PNG to write.
    title : str
    bound : float, optional
        Distortion bound drawn as a horizontal line.

    Returns
    -------
    Path
    """
    fig = new_figure()
    ax = fig.add_subplot(1, 1, 1)
    ax2 = ax.twinx()
    x = np.arange(len(rows))
    phases = [str(r.get("phase", "?")) for r in rows]
    obj = np.array([_num(r.get("objective")) for r in rows])
    dist = np.array([_num(r.get("max_distortion")) for r in rows])
    finite = obj[np.isfinite(obj)]
    if finite.size and np.all(finite > 0):
        ax.set_yscale("log")
    _plot_phase_spans(ax, x, obj, phases)
    _mark_failed_solves(ax, x, rows)
    if len(rows):
        from matplotlib.ticker import MaxNLocator

        ax.set_xlim(-0.5, len(rows) - 0.5)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    dmask = np.isfinite(dist) & (dist > 0)
    if dmask.any():
        ax2.plot(x[dmask], dist[dmask], "s--", ms=3, lw=1.0, color="#ff7f0e", label="max distortion (SVD)")
        ax2.set_yscale("log")
    ks = np.array([_num(r.get("k")) for r in rows])
    if np.isfinite(ks).any():
        ax2.step(x, ks, where="mid", color="#2ca02c", lw=1.2, label="k (eqc step)")
        ax2.set_yscale("log")
    if bound is not None and np.isfinite(bound):
        ax2.axhline(bound, color="#ff7f0e", lw=0.8, ls="-.", label=f"bound {bound:.6g}")
    for a in (ax, ax2):
        if a.get_yscale() == "log":
            _plain_log_labels(a)
    ax.set_xlabel("solve")
    ax.set_ylabel("objective")
    ax2.set_ylabel("max distortion σmax/σmin")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    if h1 or h2:
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
    if not rows:
        ax.text(0.5, 0.5, "no solves recorded", transform=ax.transAxes, ha="center")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_png(fig, Path(path))


def _plot_phase_spans(ax: Any, x: np.ndarray, obj: np.ndarray, phases: list[str]) -> None:
    """The objective per run of equal phases, each in its colour, separated and labelled on top."""
    start = 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            ph = phases[start]
            colour = _PHASE_COLOURS.get(ph, "#17becf")
            sel = slice(start, i)
            ax.plot(x[sel], obj[sel], "o-", ms=3, lw=1.2, color=colour, label=f"objective ({ph})")
            if start > 0:
                ax.axvline(start - 0.5, color="grey", lw=0.8, ls=":")
            ax.text((start + i - 1) / 2, 1.01, ph, transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=8, color=colour)
            start = i


def _mark_failed_solves(ax: Any, x: np.ndarray, rows: Sequence[dict]) -> None:
    """A red cross at the foot of every solve that was not optimal, its statuses in the legend."""
    failed = np.array([str(r.get("status", "optimal")) not in ("optimal", "optimal_inaccurate") for r in rows], bool)
    if failed.any():
        ax.plot(x[failed], np.full(failed.sum(), 0.04), "x", ms=8, mew=2, color="#d62728",
                transform=ax.get_xaxis_transform(), label="solve not optimal (" + ", ".join(
                    sorted({str(r.get("status")) for r, f in zip(rows, failed, strict=False) if f})) + ")")


def plot_distortion_hist(distortion: np.ndarray, path: str | os.PathLike, *, bound: float | None = None,
                         bound_label: str = "bound", title: str = "") -> Path:
    """Histogram of per-element distortion σmax/σmin with the bound as a vertical line.

    Parameters
    ----------
    distortion : ndarray, shape (m,)
    path : path
    bound : float, optional
    bound_label : str
    title : str
        Prefix of the title; the max and the fraction within 5% of it are appended.

    Returns
    -------
    Path
    """
    d = np.asarray(distortion, dtype=float)
    fin = d[np.isfinite(d)]
    fig = new_figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    if fin.size:
        dmax = float(fin.max())
        near = float(np.mean(d >= 0.95 * dmax))
        lo = max(1.0, float(fin.min()))
        log_x = dmax / lo > 20
        bins = np.geomspace(lo, dmax * 1.0001, 50) if log_x else 50
        ax.hist(fin, bins=bins, color="#1f77b4", alpha=0.85)
        if log_x:
            ax.set_xscale("log")
        stats = f"max {dmax:.6g}; {near:.1%} of {d.size} elements within 5% of the max"
    else:
        stats = "no finite distortion"
    if d.size > fin.size:
        stats += f"; {d.size - fin.size} degenerate (σmin = 0)"
    if bound is not None and np.isfinite(bound):
        ax.axvline(bound, color="#d62728", lw=1.5, ls="--", label=f"{bound_label} {bound:.4g}")
        ax.legend(fontsize=8)
    ax.set_xlabel("distortion σmax/σmin per element")
    ax.set_ylabel("elements")
    ax.set_title((f"{title}\n" if title else "") + stats, fontsize=9)
    fig.tight_layout()
    return save_png(fig, Path(path))
