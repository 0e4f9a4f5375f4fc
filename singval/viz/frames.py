"""Frame-triad pictures of rotations (matplotlib, no pyplot state): geodesic strips, Karcher means,
the Figure 11 exploration grid."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from singval.metrics.rotation_checks import angle_deg
from singval.viz.figure import new_figure, save_png

__all__ = ["draw_frame", "plot_explore", "plot_geodesic", "plot_karcher"]

_CORNER_NAMES = ("top-left", "top-right", "bottom-left", "bottom-right")


_AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")  # x red, y green, z blue
_AZIM, _ELEV = np.radians(-60.0), np.radians(22.0)
#: Screen right, screen up and toward-the-viewer directions of the fixed oblique view (world z up).
_TOWARD = np.array([np.cos(_ELEV) * np.cos(_AZIM), np.cos(_ELEV) * np.sin(_AZIM), np.sin(_ELEV)])
_RIGHT = np.array([-np.sin(_AZIM), np.cos(_AZIM), 0.0])
_UP = np.cross(_TOWARD, _RIGHT)
_LEGEND = "frames: x red, y green, z blue (lighter: pointing away from the viewer); view azimuth -60°, elevation 22°"


def draw_frame(ax, R: np.ndarray, x: float, y: float, size: float, *, alpha: float = 1.0, lw: float = 1.8,
               faint: bool = False, zorder: float = 3.0, circle: bool = True) -> None:
    """Draw rotation ``R`` as its three columns (images of x, y, z) from ``(x, y)``, projected obliquely.

    Axes pointing away from the viewer are drawn lighter and first. ``faint``: a wide translucent
    version (for overlaying a reference). ``circle``: the sphere's silhouette, for scale.
    """
    R = np.asarray(R, dtype=float)
    depth = R.T @ _TOWARD
    if circle and not faint:
        from matplotlib.patches import Circle

        ax.add_patch(Circle((x, y), size, fill=False, lw=0.5, ec="#bbbbbb", zorder=zorder - 1))
    for k in np.argsort(depth):
        v = R[:, k]
        dx, dy = size * float(v @ _RIGHT), size * float(v @ _UP)
        a = alpha if depth[k] >= 0 else alpha * 0.45
        if faint:
            ax.plot([x, x + dx], [y, y + dy], color=_AXIS_COLOURS[k], lw=lw * 3.2, alpha=0.22 * alpha,
                    solid_capstyle="round", zorder=zorder - 0.5)
        else:
            z = zorder + (0.2 if depth[k] >= 0 else 0.0)
            ax.plot([x, x + dx], [y, y + dy], color=_AXIS_COLOURS[k], lw=lw, alpha=a, solid_capstyle="round",
                    zorder=z)
            ax.plot([x + dx], [y + dy], "o", ms=lw * 1.5, color=_AXIS_COLOURS[k], alpha=a, zorder=z)


def _key(ax, x: float, y: float, size: float) -> None:
    draw_frame(ax, np.eye(3), x, y, size, lw=1.4)
    for k, label in enumerate("xyz"):
        v = np.eye(3)[:, k]
        ax.text(x + 1.3 * size * float(v @ _RIGHT), y + 1.3 * size * float(v @ _UP), label, fontsize=7,
                color=_AXIS_COLOURS[k], ha="center", va="center")
    ax.text(x, y - 1.45 * size, "identity", fontsize=7, ha="center", va="top", color="#555555")


def _frame_axes(ax) -> None:
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for sp in ax.spines.values():
        sp.set_visible(False)


def _g(v: float) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.3g}"


def _sig(v: float) -> str:
    """A singular value near 1 as ``1 ± δ``."""
    if v is None or not np.isfinite(v):
        return "-"
    d = v - 1.0
    return "1" if abs(d) < 1e-12 else f"1 {'+' if d > 0 else '−'} {abs(d):.2g}"


def plot_geodesic(paths: np.ndarray, slerps: np.ndarray, per_path: Sequence[dict], path: Path, *, title: str,
                  tol_deg: float, raw: dict, max_paths: int = 8, max_frames: int = 17) -> Path:
    """A strip of the ``n+1`` frames of each path, scipy's Slerp overlaid faintly, and per-node errors.

    Parameters
    ----------
    paths, slerps : ndarray, shape (B, n+1, 3, 3)
    per_path : list of dict
        ``slerp_error_deg``, ``step_angles_deg``, ``expected_step_deg``, ``angle_deg``, ``key`` per path.
    """

    B, n1 = paths.shape[:2]
    n = n1 - 1
    shown = min(B, max_paths)
    stride = int(np.ceil(n1 / max_frames))
    idx = np.unique(np.append(np.arange(0, n1, stride), n))
    size, dy = 0.42, 1.3
    x0, x1, y0, y1 = -2.4, len(idx) + 0.9, -(shown - 1) * dy - 1.0, 0.95
    width = max(8.0, 0.8 * (x1 - x0) + 0.4)
    strip_h = (width * 0.96) * (y1 - y0) / (x1 - x0)
    chart_h, top_h, gap_h, bottom_h = 2.5, 1.05, 0.7, 0.55
    height = top_h + strip_h + gap_h + chart_h + bottom_h
    fig = new_figure(width, height)
    top = fig.add_gridspec(1, 1, left=0.02, right=0.98, top=1 - top_h / height,
                           bottom=(bottom_h + chart_h + gap_h) / height)
    charts = fig.add_gridspec(1, 2, left=0.08, right=0.97, top=(bottom_h + chart_h) / height,
                              bottom=bottom_h / height, wspace=0.3)
    ax = fig.add_subplot(top[0, 0])
    for b in range(shown):
        y = -b * dy
        for col, i in enumerate(idx):
            draw_frame(ax, slerps[b, i], col, y, size, faint=True)
            draw_frame(ax, paths[b, i], col, y, size)
            if b == 0:
                ax.text(col, y + 0.5, f"t={i}/{n}", fontsize=7, ha="center", va="bottom", color="#444444")
        p = per_path[b]
        ax.text(-0.75, y, f"{p['key']}\n{p['angle_deg']:.1f}°", fontsize=8, ha="right", va="center")
        ax.text(len(idx) - 0.4, y, f"max {_g(p['max_slerp_error_deg'])}°\noff SLERP", fontsize=7, ha="left",
                va="center", color="#444444")
    _key(ax, -1.9, -(shown - 1) * dy - 0.55, 0.22)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    _frame_axes(ax)
    more = f"; {B - shown} more path(s) in result.json" if shown < B else ""
    sub = f"every {stride}th frame (and the last); " if stride > 1 else ""
    ax.set_title(f"ours (solid) vs scipy Slerp (faint, wide); {sub}{_LEGEND}{more}", fontsize=7.5, color="#333333")
    e_ax, s_ax = fig.add_subplot(charts[0, 0]), fig.add_subplot(charts[0, 1])
    t = np.arange(n1) / n
    for p in per_path[:shown]:
        err = np.asarray(p["slerp_error_deg"], dtype=float)
        inner = slice(1, n) if n > 1 else slice(0, 0)
        if n > 1:
            e_ax.semilogy(t[inner], np.maximum(err[inner], 1e-12), "o-", ms=3, lw=1, label=p["key"])
        steps = np.asarray(p["step_angles_deg"], dtype=float)
        s_ax.plot((np.arange(n) + 0.5) / n, steps - p["expected_step_deg"], "o-", ms=3, lw=1, label=p["key"])
    if n > 1:
        e_ax.axhline(tol_deg, color="#d62728", ls="--", lw=1, label=f"certify tol {tol_deg:g}°")
        e_ax.legend(fontsize=7, loc="best", framealpha=0.8)
    else:
        e_ax.text(0.5, 0.5, "n = 1: no inner rotations", transform=e_ax.transAxes, ha="center")
    e_ax.set_xlabel("t = i/n")
    e_ax.set_ylabel("angle to SLERP (°)")
    e_ax.set_title("inner nodes vs scipy Slerp", fontsize=9)
    s_ax.axhline(0.0, color="grey", lw=0.8)
    s_ax.set_xlabel("segment midpoint t")
    s_ax.set_ylabel("step angle − total/n (°)")
    s_ax.set_title("constant speed: step angles minus their ideal", fontsize=9)
    from matplotlib.ticker import FuncFormatter

    s_ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.1e}" if v else "0"))
    fig.suptitle(f"{title}\nmax angle to SLERP {_g(max(p['max_slerp_error_deg'] for p in per_path))}° "
                 f"(tol {tol_deg:g}°); " + (f"raw inner σ in [{_sig(raw['sigma_min'])}, {_sig(raw['sigma_max'])}]"
                                            if np.isfinite(raw["sigma_min"]) else "no inner matrices (n = 1)"),
                 fontsize=10)
    return save_png(fig, Path(path))


def plot_karcher(R: np.ndarray, w: np.ndarray, mean: np.ndarray, chains: np.ndarray, refs: dict, path: Path, *,
                 title: str, facts: dict) -> Path:
    """The inputs on a ring around their mean, each with its chain of ``n_links`` frames to the mean, and
    the mean next to the independent references.

    Parameters
    ----------
    R : ndarray, shape (k, 3, 3) ; w : ndarray, shape (k,) ; mean : ndarray, shape (3, 3)
    chains : ndarray, shape (k, n+1, 3, 3)
        NaN rows for zero-weight inputs.
    refs : dict of str -> ndarray (3, 3)
        Reference means (drawn beside ours with their angle to it).
    """

    k = len(R)
    fig = new_figure(11.0, 6.2)
    gs = fig.add_gridspec(1, 2, width_ratios=[2.6, 1.0], wspace=0.05, left=0.01, right=0.99, top=0.84, bottom=0.01)
    ax = fig.add_subplot(gs[0, 0])
    ring = 2.7
    size = 0.42 if k <= 12 else max(0.18, 0.42 * 12 / k)
    draw_frame(ax, mean, 0.0, 0.0, 0.55, lw=2.6, zorder=6)
    ax.text(0.0, -0.7, "mean", fontsize=9, ha="center", va="top", fontweight="bold")
    for j in range(k):
        th = np.pi / 2 - 2 * np.pi * j / k
        x, y = ring * np.cos(th), ring * np.sin(th)
        zero = w[j] <= 0
        ax.plot([0.75 * np.cos(th), x - 0.55 * np.cos(th)], [0.75 * np.sin(th), y - 0.55 * np.sin(th)],
                color="#dddddd", lw=0.8, zorder=1)
        draw_frame(ax, R[j], x, y, size, alpha=0.35 if zero else 1.0)
        ch = chains[j]
        if not zero and np.isfinite(ch).all() and k <= 24:
            m = len(ch) - 1
            r0, r1 = 0.95, ring - 1.05 * size  # chain frames between the mean's circle and the input's
            for i in range(1, m):
                rad = r1 - (r1 - r0) * (i - 1) / max(m - 2, 1) if m > 2 else (r0 + r1) / 2
                draw_frame(ax, ch[i], rad * np.cos(th), rad * np.sin(th), 0.5 * size, alpha=0.75, lw=1.1,
                           circle=False)
        label = f"{j}: w={w[j]:.3g}" + (" (ignored)" if zero else f"\n{angle_deg(R[j], mean):.1f}° to mean")
        ax.text(x + 1.05 * size * np.cos(th) + (0.1 if np.cos(th) >= 0 else -0.1), y + 1.05 * size * np.sin(th),
                label, fontsize=7, ha="left" if np.cos(th) > 0.2 else ("right" if np.cos(th) < -0.2 else "center"),
                va="bottom" if np.sin(th) > 0.2 else ("top" if np.sin(th) < -0.2 else "center"), color="#333333")
    _key(ax, -ring - 1.0, -ring - 0.4, 0.3)
    ax.set_xlim(-ring - 1.6, ring + 1.6)
    ax.set_ylim(-ring - 1.1, ring + 1.1)
    _frame_axes(ax)
    ax.set_title(f"inputs (ring) with their chains of {facts['n_links']} links to the shared mean\n{_LEGEND}",
                 fontsize=7.5, color="#333333")
    rx = fig.add_subplot(gs[0, 1])
    items = [("ours", mean, None)] + [(name, M, float(angle_deg(M, mean))) for name, M in refs.items()]
    for i, (name, M, a) in enumerate(items):
        y = -i * 1.7
        draw_frame(rx, mean, 0.0, y, 0.5, faint=True)
        draw_frame(rx, M, 0.0, y, 0.5, lw=2.2)
        rx.text(0.75, y, name + ("" if a is None else f"\n{a:.3g}° from ours"), fontsize=8, va="center")
    rx.set_xlim(-0.8, 2.6)
    rx.set_ylim(-1.7 * (len(items) - 1) - 0.9, 0.9)
    _frame_axes(rx)
    rx.set_title("the mean vs independent references\n(ours faint underneath)", fontsize=8)
    ball = ("inputs in a ball of diameter < π" if facts["in_ball_of_diameter_pi"]
            else "NO ball of diameter < π found: the mean may not be unique")
    fig.suptitle(f"{title}\nangle to the Riemannian mean {_g(facts['angle_to_riemannian_mean_deg'])}°, to the "
                 f"discrete minimiser {_g(facts['angle_to_discrete_minimiser_deg'])}°, to the chordal mean "
                 f"{_g(facts['angle_to_chordal_mean_deg'])}°\n{ball} (radius {facts['enclosing_radius_deg']:.1f}°)",
                 fontsize=9.5)
    return save_png(fig, Path(path))


def plot_explore(ours: np.ndarray, alexa: np.ndarray, b_ours: dict, b_alexa: dict, path: Path, *, title: str,
                 n_links: int, tol_deg: float = 1e-3) -> Path:
    """Both grids of frames side by side, border cells highlighted, each border's deviation from the
    geodesic between its corners written beside it.

    Parameters
    ----------
    ours, alexa : ndarray, shape (rows, cols, 3, 3)
    b_ours, b_alexa : dict
        ``border_deviation_deg`` of each grid.
    """
    from matplotlib.patches import Rectangle


    rows, cols = ours.shape[:2]
    cell = 1.25
    data_w, data_h = cols * cell + 1.2, rows * cell + 1.2
    scale = min(0.62, 10.0 / data_w, 9.0 / data_h)  # inches per data unit
    top_in = 1.25
    width, height = max(2 * data_w * scale + 0.5, 9.5), data_h * scale + top_in + 0.15
    fig = new_figure(width, height)
    grid_spec = fig.add_gridspec(1, 2, left=0.01, right=0.99, top=1 - top_in / height, bottom=0.15 / height,
                                 wspace=0.5 / width)
    size = 0.44
    corners = {(0, 0): "TL", (0, cols - 1): "TR", (rows - 1, 0): "BL", (rows - 1, cols - 1): "BR"}
    for p, (grid, dev, label) in enumerate(((ours, b_ours, f"ours: Karcher means (eq. 22), n_links = {n_links}"),
                                            (alexa, b_alexa, "Alexa 2002: exp(Σ w log R)"))):
        ax = fig.add_subplot(grid_spec[0, p])
        for r in range(rows):
            for c in range(cols):
                x, y = c * cell, -r * cell
                border = r in (0, rows - 1) or c in (0, cols - 1)
                fc = "#e6e6e6" if (r, c) in corners else ("#fff1c2" if border else "white")
                ax.add_patch(Rectangle((x - cell / 2 + 0.04, y - cell / 2 + 0.04), cell - 0.08, cell - 0.08, fc=fc,
                                       ec="#cccccc", lw=0.6, zorder=0))
                if (r, c) in corners:
                    ax.text(x - cell / 2 + 0.1, y + cell / 2 - 0.1, corners[(r, c)], fontsize=6.5, va="top",
                            color="#555555")
                draw_frame(ax, grid[r, c], x, y, size, lw=1.6)
        w, h = (cols - 1) * cell, (rows - 1) * cell
        fmt = {k: f"{k} {v['curve_deg']:.2g}°" for k, v in dev.items()}
        col = {k: "#2c7a2c" if v["curve_deg"] <= tol_deg else "#c0392b" for k, v in dev.items()}
        ax.text(w / 2, cell / 2 + 0.08, fmt["top"], ha="center", va="bottom", fontsize=8, color=col["top"])
        ax.text(w / 2, -h - cell / 2 - 0.08, fmt["bottom"], ha="center", va="top", fontsize=8, color=col["bottom"])
        ax.text(-cell / 2 - 0.08, -h / 2, fmt["left"], ha="right", va="center", rotation=90, fontsize=8,
                color=col["left"])
        ax.text(w + cell / 2 + 0.08, -h / 2, fmt["right"], ha="left", va="center", rotation=270, fontsize=8,
                color=col["right"])
        ax.set_xlim(-cell / 2 - 0.6, w + cell / 2 + 0.6)
        ax.set_ylim(-h - cell / 2 - 0.6, cell / 2 + 0.6)
        _frame_axes(ax)
        worst = max(v["curve_deg"] for v in dev.values())
        ax.set_title(f"{label}\nborders off the geodesics: max {worst:.3g}°", fontsize=9)
    fig.suptitle(f"{title}\nborder cells highlighted, corners grey; per border: max angle off the geodesic "
                 f"between its corners (green: within {tol_deg:g}°)\n{_LEGEND}", fontsize=8.5)
    return save_png(fig, Path(path))
