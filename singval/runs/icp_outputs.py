"""The files of a ``nonrigid_icp`` run (paper §6.2, Figures 5–9): ``mesh.vtu`` (the volumetric map of the
enclosing tet mesh, per-tet isometric distortion as cell data), ``deformed.vtu`` (the registered source Φ(S)),
``target.vtu``, ``registration.png`` (source, deformed source, volumetric map and target coloured by isometric
distortion), ``sequence.png`` (the deformation sequence, Figure 9 style), ``convergence.png`` and the
``result.json`` fields.

The facts are recomputed here from the final positions, independently of the app: σ of every tet by numpy
SVD, the best global scale ``s = sqrt(max σmax · min σmin)``, the isometric distortion
``sqrt(max σmax / min σmin)`` (= ``max_j max(σmax_j / s, s / σmin_j)``) and flips (``det <= 0``); the fit
(RMS distance target → Φ(S)); with a synthetic target the correspondence error against the true images
``Ψ(p)``; the Hausdorff distance (observed part of Φ(S) ↔ target). Every method is certified against
bsi(``k_max``) without flips; the status is ``certified`` only when the app and this check agree. Lengths
are in target units, ``*_pct`` in % of the source's bounding-box diagonal.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from singval.apps.result import BOUND_VIOLATED, CERTIFIED
from singval.config.models import NonrigidIcpConfig
from singval.runs.outputs import history_totals
from singval.viz.colors import field_color_range

__all__ = ["isometric_facts", "plot_icp_convergence", "write_icp_outputs"]

log = logging.getLogger(__name__)


def isometric_facts(V: np.ndarray, T: np.ndarray, U: np.ndarray) -> dict:
    """σ, the best global scale, per-tet and max isometric distortion and flips of ``V -> U`` (numpy SVD)."""
    from singval.mesh import element_differentials

    A = element_differentials(V, T, U)
    s = np.linalg.svd(A, compute_uv=False)
    smax, smin = s[:, 0], s[:, -1]
    det = np.linalg.det(A)
    lo = float(smin.min())
    scale = float(np.sqrt(smax.max() * max(lo, 0.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.maximum(smax / scale, np.where(smin > 0, scale / np.where(smin > 0, smin, 1.0), np.inf)) \
            if scale > 0 else np.full(len(T), np.inf)
    return {"sigma_max": smax, "sigma_min": smin, "det": det, "per_element": per, "scale": scale,
            "max": float(np.sqrt(smax.max() / lo)) if lo > 0 else float("inf"), "flips": int(np.sum(det <= 0))}


def plot_icp_convergence(history: list[dict], path: Path, *, k_max: float, diag: float, title: str = "") -> Path:
    """Fit (RMS target → Φ(S), % of the diagonal) and max isometric distortion per outer iteration, with the
    bsi ``k`` schedule (or the baseline's λ_r) and ``k_max``."""
    from singval.viz.figure import new_figure, save_png

    fig = new_figure(8.0, 4.4)
    ax = fig.add_subplot(1, 1, 1)
    ax2 = ax.twinx()
    n = np.array([int(r.get("iteration", i)) for i, r in enumerate(history)])
    fit = np.array([100.0 * float(r.get("fit_rms") or np.nan) / diag for r in history])
    dist = np.array([float(r.get("max_distortion") or np.nan) for r in history])
    ax.plot(n, fit, "o-", ms=3, color="#1f77b4", label="fit RMS (% diagonal)")
    ax2.plot(n, dist, "s--", ms=3, color="#ff7f0e", label="max isometric distortion")
    ks = np.array([np.nan if r.get("k") is None else float(r["k"]) for r in history])
    if np.isfinite(ks).any():
        ax2.step(n, ks, where="mid", color="#2ca02c", lw=1.2, label="k (bsi schedule)")
    ax2.axhline(k_max, color="#d62728", lw=0.8, ls="-.", label=f"k_max {k_max:g}")
    lam = [r.get("lambda_r") for r in history]
    if any(v is not None for v in lam):
        ax.text(0.01, 0.02, "λ_r: " + ", ".join(f"{v:.2g}" for v in lam if v is not None), fontsize=7,
                transform=ax.transAxes)
    if np.all(fit[np.isfinite(fit)] > 0) and np.isfinite(fit).any():
        from matplotlib.ticker import FuncFormatter

        ax.set_yscale("log")
        plain = FuncFormatter(lambda v, _: f"{v:.3g}")
        ax.yaxis.set_major_formatter(plain)
        ax.yaxis.set_minor_formatter(plain)
    ax.set_xlabel("outer iteration")
    ax.set_ylabel("fit RMS (% of the source diagonal)")
    ax2.set_ylabel("isometric distortion")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_png(fig, Path(path))


def _picture(what: str, fn, *args, **kwargs) -> str | None:
    from singval.viz import RenderError

    try:
        fn(*args, **kwargs)
    except (RenderError, RuntimeError, OSError, ValueError) as exc:
        log.warning("%s not written: %s", what, exc)
        return f"{type(exc).__name__}: {exc}"
    return None


def _ground_truth(res, pair, diag: float) -> dict:
    """Correspondence errors against the true images and the true deformation's own distortion."""
    from singval.apps.nonrigid_icp import correspondence_error, isometric_distortion

    if pair is None:
        return {"ground_truth": False}
    ce = correspondence_error(res.deformed, pair.truth)
    ce0 = correspondence_error(res.sequence[0], pair.truth)
    gt = isometric_distortion(res.map.V, res.map.T, pair.deformation(res.map.V))
    return {"ground_truth": True, "correspondence_mean": float(ce.mean()), "correspondence_max": float(ce.max()),
            "correspondence_observed_mean": float(ce[pair.observed].mean()) if pair.observed.any() else None,
            "correspondence_mean_pct": 100 * float(ce.mean()) / diag,
            "correspondence_max_pct": 100 * float(ce.max()) / diag,
            "rigid_correspondence_mean_pct": 100 * float(ce0.mean()) / diag,
            "observed_fraction": float(pair.observed.mean()), "truth_max_isometric_distortion": float(gt.max),
            "truth_flips": int(gt.flips), "pair": pair.info}


def _write_sequence(res, path: Path) -> Path:
    """``sequence.npz`` (for ``singval view``'s step slider): ``positions`` (s, ns, 3) float32, the registered
    source after each history row; ``faces`` (ks, 3); ``distortion`` (s, ks) float32, per-face isometric
    distortion of each step's map; ``labels`` (s,) str."""
    from singval.apps.nonrigid_icp.figures import face_distortion
    from singval.atomic import atomic_target

    labels = []
    for i, row in enumerate(res.history[:len(res.sequence)]):
        extra = f" k = {row['k']:.3g}" if row.get("k") is not None else ""
        labels.append(f"n = {row.get('iteration', i)}{extra}")
    with atomic_target(path, suffix=".tmp.npz") as tmp:
        np.savez_compressed(tmp, positions=np.asarray(res.sequence, dtype=np.float32),
                            faces=np.asarray(res.source[1], dtype=np.int64),
                            distortion=np.asarray([face_distortion(res, Um) for Um in res.map_sequence],
                                                  dtype=np.float32),
                            labels=np.asarray(labels + [""] * (len(res.sequence) - len(labels))))
    return path


def write_icp_outputs(res, cfg: NonrigidIcpConfig, inputs: Any, folder: Path) -> dict:
    """Write the files of an :class:`~singval.apps.nonrigid_icp.IcpResult`; return its ``result.json`` fields
    (``facts``: fit, correspondence error when the truth is known, Hausdorff, max isometric distortion,
    flips, ``k_max``, ``certified``)."""
    from singval.apps.nonrigid_icp import hausdorff
    from singval.apps.nonrigid_icp.figures import face_distortion
    from singval.apps.nonrigid_icp.geometry import bbox_diagonal, closest_points
    from singval.mesh import save

    folder = Path(folder)
    m = res.map
    V, T, U = np.asarray(m.V, float), np.asarray(m.T, np.int64), np.asarray(m.U, float)
    k, rtol = float(res.k_max), float(cfg.certify.rtol)
    iso = isometric_facts(V, T, U)
    ok = bool(iso["max"] <= k * (1 + rtol) and iso["flips"] == 0)
    status, notes = (CERTIFIED if ok and res.certified else BOUND_VIOLATED), []
    if ok != res.certified:
        notes.append(f"the app's certificate ({'certified' if res.certified else 'not certified'}) and the SVD "
                     f"recomputed from the final positions ({'certified' if ok else 'not certified'}) disagree")
    if not ok:
        notes.append(f"max isometric distortion {iso['max']:.6g} vs k_max {k:g} (rtol {rtol:g}), {iso['flips']} "
                     f"flipped tets" + ("" if cfg.method == "bsi" else f"; method {cfg.method} does not bound the "
                                        "distortion, it is only measured against bsi(k_max)"))
    for n in notes:
        log.warning(n)

    SV, SF = (np.asarray(a) for a in res.source)
    TV, TF = (np.asarray(a) for a in res.target)
    P = np.asarray(res.deformed, float)
    diag = bbox_diagonal(SV)
    t2s = closest_points(TV, P, SF).distance
    s2t = closest_points(P, TV, TF).distance
    pair = inputs.pair
    observed = None if pair is None else pair.observed
    hd = hausdorff(P, SF, TV, TF, a_mask=observed)
    fit_rms, fit_rms_source = float(np.sqrt(np.mean(t2s**2))), float(np.sqrt(np.mean(s2t**2)))
    app_fit = res.history[-1].get("fit_rms") if res.history else None
    if app_fit is not None and abs(app_fit - fit_rms) > 1e-6 * fit_rms + 1e-12 * diag:
        notes.append(f"fit RMS recomputed ({fit_rms:.9g}) differs from the app's last history row ({app_fit:.9g})")

    fdist = face_distortion(res)
    save(folder / "mesh.vtu", U, T, point_data={"rest": V, "displacement": U - V},
         cell_data={"isometric_distortion": iso["per_element"], "sigma_max": iso["sigma_max"],
                    "sigma_min": iso["sigma_min"], "det": iso["det"]})
    pdata = {"rest": SV, "displacement": P - SV}
    if pair is not None:
        pdata.update(truth=pair.truth, correspondence_error=np.linalg.norm(P - pair.truth, axis=1),
                     observed=pair.observed.astype(float))
    save(folder / "deformed.vtu", P, SF, point_data=pdata, cell_data={"isometric_distortion": fdist})
    save(folder / "target.vtu", TV, TF, point_data={"distance_to_deformed": t2s})
    _write_sequence(res, folder / "sequence.npz")

    name = cfg.name or cfg.app
    # shared by both pictures, so their colours compare
    clim = field_color_range("isometric_distortion", iso["per_element"], k)
    pics = {
        "registration": _picture("registration.png", res.render, folder / "registration.png", clim=clim),
        "sequence": _picture("sequence.png", res.render_sequence, folder / "sequence.png",
                             steps=cfg.sequence_steps, clim=clim),
    }
    plot_icp_convergence(res.history, folder / "convergence.png", k_max=k, diag=diag,
                         title=f"{name} (nonrigid_icp, {cfg.method}): {status}")

    gt = _ground_truth(res, pair, diag)
    facts = {
        "method": cfg.method, "k_max": k, "certified": status == CERTIFIED, "max_isometric_distortion": iso["max"],
        "mean_isometric_distortion": float(res.distortion.mean), "flips": iso["flips"], "scale": iso["scale"],
        "fit_rms": fit_rms, "fit_rms_pct": 100 * fit_rms / diag, "fit_rms_source": fit_rms_source,
        "hausdorff": hd, "hausdorff_pct": 100 * hd / diag,
        "hausdorff_over": "observed source vertices" if pair is not None else "all source vertices",
        "source_diagonal": diag, **gt,
        "n_source_vertices": len(SV), "n_target_vertices": len(TV), "n_tets": len(T),
        "outer_iterations": len(res.history) - 1, "k_final": m.extra.get("k_final"),
        "source": inputs.source_label, "target": inputs.target_label, "time": float(res.total_time),
    }
    corr = (f", correspondence {facts['correspondence_mean_pct']:.3g}% mean / {facts['correspondence_max_pct']:.3g}% "
            "max" if pair is not None else "")
    headline = (f"{name}: {cfg.method}, {len(T)} tets, {facts['outer_iterations']} outer iterations: fit "
                f"{facts['fit_rms_pct']:.3g}%{corr}, Hausdorff {facts['hausdorff_pct']:.3g}% (of the diagonal); max "
                f"isometric distortion {iso['max']:.6g} (k_max {k:g}), flips {iso['flips']}, "
                f"{'certified' if ok else 'NOT certified'} bsi({k:g}), {res.total_time:.1f} s")
    log.info("%s", headline)
    smin, smax = float(iso["sigma_min"].min()), float(iso["sigma_max"].max())
    certificate = {"ok": ok, "k_max": k, "rtol": rtol, "measure": "sqrt(max σmax / min σmin), no flips",
                   "max_isometric_distortion": iso["max"], "max_distortion": iso["max"], "flips": iso["flips"],
                   "scale": iso["scale"], "min_sigma_min": smin, "max_sigma_max": smax,
                   "worst_violation": float(max(0.0, iso["max"] / k - 1.0)),
                   "app_reported": m.certificate.summary()}
    files = ["result.json", "run.log", "mesh.vtu", "deformed.vtu", "target.vtu", "sequence.npz", "convergence.png"]
    files += [f"{p}.png" for p, why in pics.items() if why is None]
    history = [{k2: v for k2, v in r.items() if not isinstance(v, (list, dict, np.ndarray))} for r in res.history]
    return {
        "status": status,
        "headline": headline,
        "objective": m.objective,
        "solver": {"name": m.solver, "version": m.solver_version},
        "mesh": {"dim": 3, "n_vertices": len(V), "n_elements": len(T)},
        "iterations": facts["outer_iterations"],
        "certificate": certificate,
        "facts": facts,
        "params": res.params,
        "extra": m.extra,
        "history": history,
        "solves": m.iterations,
        "totals": {**history_totals(m.iterations), "app_time": float(res.total_time)},
        "notes": notes,
        "pictures": {p: "ok" if why is None else why for p, why in pics.items()},
        "files": files,
    }
