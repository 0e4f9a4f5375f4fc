"""Pictures of a registration: Figure 5/7-style triplets, the Figure 9 sequence strip, the Figure 6 plot.

The surface pictures use :func:`singval.viz.render_surfaces` (off-screen pyvista); each
source triangle is coloured by the isometric distortion of the tet of M that holds its
centroid. The Figure 6 plot uses matplotlib (Agg).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from singval.apps.nonrigid_icp.measures import IsometricDistortion, isometric_distortion

__all__ = ["Registration", "face_distortion", "render_registration", "render_sequence", "plot_distortion_summary"]


class Registration(Protocol):
    """What the pictures read of a registration (:class:`~singval.apps.nonrigid_icp.result.IcpResult` has it).

    A protocol rather than an import of ``result``, which imports this module for ``IcpResult.render``.
    """

    method: str
    source: tuple[NDArray[np.float64], NDArray[np.int64]]
    target: tuple[NDArray[np.float64], NDArray[np.int64]]
    deformed: NDArray[np.float64]
    map: Any  # MapResult: V (n, 3), T (m, 4), U (n, 3)
    distortion: IsometricDistortion
    history: list[dict]
    sequence: list[NDArray[np.float64]]
    map_sequence: list[NDArray[np.float64]]
    k_max: float

    @property
    def face_tets(self) -> NDArray[np.int64]:
        """The tet of the rest mesh holding each source triangle's centroid, shape (ks,)."""
        ...


def face_distortion(result: Registration, U: NDArray | None = None) -> NDArray[np.float64]:
    """Isometric distortion per source triangle (of the tet holding its rest centroid), shape (ks,).

    Parameters
    ----------
    result : Registration (an IcpResult)
    U : ndarray, shape (n, 3), optional
        A map of M (default the final one).
    """
    per = isometric_distortion(result.map.V, result.map.T, result.map.U if U is None else U).per_element
    return per[result.face_tets]


def render_registration(result: Registration, path: str | os.PathLike, *, clim: tuple[float, float] | None = None,
                        show_volume: bool = True, title: str | None = None,
                        window_size: tuple[int, int] | None = None) -> Path:
    """Source S, deformed source Φ(S) and target T side by side (paper Figures 5 and 7).

    Parameters
    ----------
    result : Registration (an IcpResult)
    path : str or PathLike
        PNG to write.
    clim : (float, float), optional
        Colour range of the isometric distortion (default ``(1, max(k_max, max distortion))``).
    show_volume : bool
        Add a fourth panel: the deformed enclosing mesh, coloured per tet.
    title : str, optional
        Prefix of the panel titles.
    window_size : (int, int), optional

    Returns
    -------
    Path
    """
    from singval.viz import render_surfaces

    SV, SF = result.source
    TV, TF = result.target
    per = result.distortion.per_element
    dist_f = face_distortion(result)
    pre = f"{title}: " if title else ""
    meshes = [(SV, SF), (result.deformed, SF), (TV, TF)]
    scalars: list = [None, dist_f, None]
    titles = [f"{pre}source", f"{pre}{result.method} (max {result.distortion.max:.3g}, "
              f"{result.distortion.flips} flips)", f"{pre}target"]
    if show_volume:
        meshes.insert(2, (result.map.U, result.map.T))
        scalars.insert(2, per)
        titles.insert(2, f"{pre}volumetric map")
    return render_surfaces(meshes, path, cell_scalars=scalars, scalar_name="distortion", clim=clim,
                           titles=titles, window_size=window_size, show_edges=False, bound=result.k_max, floor=1.0)


def render_sequence(result: Registration, path: str | os.PathLike, *, steps: int = 5,
                    clim: tuple[float, float] | None = None, with_target: bool = True,
                    window_size: tuple[int, int] | None = None) -> Path:
    """The deformation sequence ``Φ⁽ⁿ⁾(S)`` towards the target (paper Figure 9), one row.

    Parameters
    ----------
    result : Registration (an IcpResult)
    path : str or PathLike
    steps : int
        Panels of the sequence (evenly spaced over the history, first and last included).
    clim : (float, float), optional
    with_target : bool
        Append the target as the last panel.
    window_size : (int, int), optional

    Returns
    -------
    Path
    """
    from singval.viz import render_surfaces

    SF = result.source[1]
    n = len(result.sequence)
    idx = sorted(set(np.linspace(0, n - 1, max(2, min(steps, n))).round().astype(int).tolist()))
    meshes: list[Any] = []
    scalars: list[Any] = []
    titles: list[str] = []
    for i in idx:
        meshes.append((result.sequence[i], SF))
        scalars.append(face_distortion(result, result.map_sequence[i]))
        row = result.history[i]
        label = f"k = {row['k']:.2f}" if row.get("k") is not None else \
            (f"λr = {row['lambda_r']:.2g}" if row.get("lambda_r") is not None else "")
        titles.append(f"n = {row.get('iteration', i)} {label}".strip())
    if with_target:
        meshes.append(result.target)
        scalars.append(None)
        titles.append("target")
    return render_surfaces(meshes, path, cell_scalars=scalars, scalar_name="distortion", clim=clim,
                           titles=titles, window_size=window_size, show_edges=False, bound=result.k_max, floor=1.0)


def plot_distortion_summary(rows: Sequence[dict], path: str | os.PathLike, *,
                            methods: Sequence[str] | None = None, title: str | None = None) -> Path:
    """Figure 6-style plot: per pair, max (solid) and mean (dashed) isometric distortion, and flips, per method.

    Parameters
    ----------
    rows : sequence of dict
        One per (pair, method) with keys ``pair``, ``method``, ``max_distortion``,
        ``mean_distortion``, ``flips`` (and optionally ``k_max``).
    path : str or PathLike
        Image to write (PNG/PDF by extension).
    methods : sequence of str, optional
        Order of the methods (default: as they first appear).
    title : str, optional

    Returns
    -------
    Path
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    pairs = list(dict.fromkeys(r["pair"] for r in rows))
    methods = list(methods or dict.fromkeys(r["method"] for r in rows))
    colours = dict(zip(methods, ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange"], strict=False))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.2))
    x = np.arange(len(pairs))
    for m in methods:
        by = {r["pair"]: r for r in rows if r["method"] == m}
        mx = [by[p]["max_distortion"] if p in by else np.nan for p in pairs]
        mn = [by[p]["mean_distortion"] if p in by else np.nan for p in pairs]
        fl = [by[p]["flips"] if p in by else np.nan for p in pairs]
        ax1.plot(x, mx, "-o", color=colours[m], label=f"{m} max")
        ax1.plot(x, mn, "--", color=colours[m], label=f"{m} mean")
        ax2.plot(x, fl, "-o", color=colours[m], label=m)
    kmax = {r.get("k_max") for r in rows if r.get("k_max") is not None}
    for k in kmax:
        ax1.axhline(k, color="grey", lw=0.8, ls=":")
    ax1.set_ylabel("isometric distortion")
    ax1.set_yscale("log")
    ax2.set_ylabel("flipped tets")
    for ax in (ax1, ax2):
        ax.set_xticks(x)
        ax.set_xticklabels(pairs, rotation=35, ha="right", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out
