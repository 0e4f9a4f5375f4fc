"""The files of a rotation run (``rotation_geodesic``, ``karcher_mean``, ``rotation_explore``):
the ``result.json`` fields and ``picture.png`` (frame triads drawn with matplotlib, no pyplot state).

The facts are recomputed here from the returned rotations with scipy, independently of the app:

* geodesic: the angle of every node to ``scipy.spatial.transform.Slerp`` at ``t = i/n``, the spread of
  the consecutive step angles (constant speed), orthogonality and det of the saved matrices;
* Karcher mean: the angle to a Riemannian mean computed here by gradient descent with scipy's
  log/exp (``as_rotvec`` / ``from_rotvec``), to the minimiser of the discrete chain energy
  ``Σ w_j sin²(d_j / 2n)`` (what eq. 22 solves exactly; the same descent), and to the chordal
  ``Rotation.mean``;
* exploration grid: every border's distance to the geodesic between its corners by a numerical
  closest-point search along scipy's Slerp, and the angle to SLERP at the cell's parameter.

The σ range of the solver's *raw* matrices (before projection to SO(3)) is the numpy SVD that
``singval.solve`` records in each :class:`~singval.iterate.result.AtomCertificate`: the apps return the
projected rotations only.

Quaternions are written ``[x, y, z, w]`` (scipy's scalar-last convention) with ``w >= 0``; rotation
vectors in radians; matrices act on column vectors. The fields every rotation run shares (history, solver,
raw σ checks, certificate, status) are built by :mod:`singval.runs.rotation_fields`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from singval.config.models import (
    KarcherMeanConfig,
    RotationExploreConfig,
    RotationGeodesicConfig,
)
from singval.metrics.rotation_checks import (
    angle_deg,
    border_deviation_deg,
    geodesic_curve_distance_deg,
    orthogonality_error,
    quaternions,
    riemannian_means,
    slerp_path,
)
from singval.runs.rotation_fields import (
    certificate_fields,
    check,
    draw_picture,
    ends_text,
    flat_results,
    history_rows,
    raw_sigma,
    result_fields,
    sigma_checks,
    solver_facts,
    status_and_notes,
)
from singval.viz.frames import draw_frame, plot_explore, plot_geodesic, plot_karcher

__all__ = [
    "angle_deg",
    "border_deviation_deg",
    "draw_frame",
    "geodesic_curve_distance_deg",
    "orthogonality_error",
    "plot_explore",
    "plot_geodesic",
    "plot_karcher",
    "quaternions",
    "riemannian_means",
    "slerp_path",
    "write_explore_outputs",
    "write_geodesic_outputs",
    "write_karcher_outputs",
]

log = logging.getLogger(__name__)

_CORNER_NAMES = ("top-left", "top-right", "bottom-left", "bottom-right")


# -------------------------------------------------------------------------------------------- writers


def write_geodesic_outputs(sol, cfg: RotationGeodesicConfig, inputs, folder: Path) -> dict:
    """``result.json`` fields and ``picture.png`` of a :class:`~singval.apps.rotations.GeodesicSolution`.

    Certified when every node is within ``certify.angle_tol_deg`` of scipy's Slerp (the path is the
    geodesic), the solver's raw inner matrices satisfy ``σmin >= 1 - certify.rtol`` without flips, and
    the saved matrices are rotations within ``certify.orthogonality_tol``.
    """
    n = int(cfg.n_segments)
    paths = np.asarray(sol.path, dtype=float).reshape(-1, n + 1, 3, 3)
    starts, ends = np.asarray(inputs.starts), np.asarray(inputs.ends)
    per_path, refs = [], []
    for b in range(len(paths)):
        ref = slerp_path(starts[b], ends[b], n)
        refs.append(ref)
        err = angle_deg(paths[b], ref)
        steps = angle_deg(paths[b][:-1], paths[b][1:])
        total = float(angle_deg(starts[b], ends[b]))
        per_path.append({
            "key": inputs.keys[2 * b].removesuffix("from").rstrip(".") or "from/to",
            "from_quat": quaternions(starts[b]), "to_quat": quaternions(ends[b]),
            "angle_deg": total,
            "quaternions": quaternions(paths[b]),
            "matrices": paths[b],
            "slerp_quaternions": quaternions(ref),
            "slerp_error_deg": err,
            "max_slerp_error_deg": float(err.max()),
            "step_angles_deg": steps,
            "speed_spread_deg": float(steps.max() - steps.min()),
            "expected_step_deg": total / n,
            "energy": float(np.asarray(sol.energy).reshape(-1)[b]),
        })
    pairs = [(f"geodesic[{i}]" if len(sol.results) > 1 else "geodesic", r) for i, r in enumerate(sol.results)]
    raw = raw_sigma(r for _, r in pairs)
    orth, det = orthogonality_error(paths)
    c = cfg.certify
    max_err = max(p["max_slerp_error_deg"] for p in per_path)
    spread = max(p["speed_spread_deg"] for p in per_path)
    checks = {
        "slerp_error_deg": check(max_err, c.angle_tol_deg, what="max angle between the path and scipy's Slerp "
                                                                "at t = i/n (the path is the geodesic)"),
        **sigma_checks(raw, cfg, with_sigma_tol=False),
        "orthogonality": check(max(orth, det), c.orthogonality_tol, what="saved matrices: max |RᵀR - I|, "
                                                                        "|det - 1|"),
    }
    status, notes = status_and_notes(checks, pairs)
    near_pi = [p["key"] for p in per_path if p["angle_deg"] > 179.9]
    if near_pi:
        notes.append(f"{', '.join(near_pi)}: the ends are (nearly) antipodal, so the geodesic is not unique and "
                     "may differ from scipy's Slerp")
    facts = {
        "n_paths": len(paths), "n_segments": n,
        "max_slerp_error_deg": max_err,
        "max_speed_spread_deg": spread,
        "orthogonality_error": orth, "det_error": det,
        "raw_sigma_min": raw["sigma_min"], "raw_sigma_max": raw["sigma_max"], "raw_flips": raw["flips"],
        "raw_orthogonality_error": float(sol.orthogonality_error),
        "energy": [p["energy"] for p in per_path],
        "loop_status": ends_text(pairs),
        "max_iterations_per_solve_run": int(sol.max_iterations),
        "time": float(sol.time),
    }
    name = cfg.name or cfg.app
    headline = (f"{name}: {len(paths)} path(s), {n} segments: max angle to SLERP {max_err:.3g}° "
                f"(tol {c.angle_tol_deg:g}°), step-angle spread {spread:.3g}°, raw σ in "
                f"[{raw['sigma_min']:.8g}, {raw['sigma_max']:.8g}], {sol.iterations} solves, {sol.time:.2f} s")
    pic = draw_picture(plot_geodesic, paths, np.stack(refs), per_path, Path(folder) / "picture.png",
                        title=f"{name} (rotation_geodesic): {status}", tol_deg=c.angle_tol_deg, raw=raw)
    return result_fields(status, solver=solver_facts(pairs, cfg), iterations=sol.iterations,
                         certificate=certificate_fields(checks, raw, cfg), facts=facts, data={"paths": per_path},
                         rows=history_rows(pairs), app_time=sol.time, notes=notes, headline=headline, picture=pic)


def write_karcher_outputs(sol, cfg: KarcherMeanConfig, inputs, folder: Path) -> dict:
    """``result.json`` fields and ``picture.png`` of a :class:`~singval.apps.rotations.KarcherSolution`.

    Certified when the solver's raw matrices of (22) satisfy ``σmin >= 1 - certify.rtol`` without flips,
    are rotations within ``certify.sigma_tol`` (``max |σ - 1|``), and the saved mean is a rotation within
    ``certify.orthogonality_tol``. The angles to the independent Riemannian, discrete and chordal means
    are reported, not certified (the discrete mean differs from the Riemannian one by O(1/n²)).
    """
    n = None if cfg.n_links is None else int(cfg.n_links)  # None: exact mode, its "discrete" mean is the Riemannian
    R = np.asarray(inputs.rotations, dtype=float)
    w = np.asarray(sol.weights, dtype=float)
    mean = np.asarray(sol.mean, dtype=float)
    active = w > 0
    riem, riem_it, riem_ok = riemannian_means(R[active], w[active][None])
    disc, disc_it, disc_ok = riemannian_means(R[active], w[active][None], n_links=n)
    chordal = Rotation.from_matrix(R).mean(weights=w).as_matrix()
    dists = angle_deg(R, mean)
    pairs = flat_results(sol.results, "")
    main = [(s, r) for s, r in pairs if s == "main"]
    raw = raw_sigma(r for _, r in main)
    orth, det = orthogonality_error(mean)
    checks = {**sigma_checks(raw, cfg, with_sigma_tol=True),
              "mean_orthogonality": check(max(orth, det), cfg.certify.orthogonality_tol,
                                          what="the saved mean: max |RᵀR - I|, |det - 1|")}
    status, notes = status_and_notes(checks, pairs)
    for what, ok, it in (("Riemannian", riem_ok, riem_it), ("discrete", disc_ok, disc_it)):
        if not ok:
            notes.append(f"the independent {what} mean (gradient descent) did not converge in {it} steps")
    a_riem, a_disc, a_chord = (float(angle_deg(mean, M)) for M in (riem[0], disc[0], chordal))
    chains = np.asarray(sol.geodesics, dtype=float)
    chain_q = [None if not np.isfinite(ch).all() else quaternions(ch) for ch in chains]
    facts = {
        "k": len(R), "k_positive_weight": int(active.sum()), "n_links": n,
        "angle_to_riemannian_mean_deg": a_riem,
        "angle_to_discrete_minimiser_deg": a_disc,
        "angle_to_chordal_mean_deg": a_chord,
        "riemannian_mean_iterations": riem_it, "riemannian_mean_converged": riem_ok,
        "in_ball_of_diameter_pi": bool(sol.unique),
        "enclosing_radius_deg": float(np.degrees(sol.radius)),
        "max_distance_to_mean_deg": float(dists[active].max()),
        "raw_sigma_min": raw["sigma_min"], "raw_sigma_max": raw["sigma_max"], "raw_flips": raw["flips"],
        "energy": float(sol.energy),
        "iterations_main": int(sol.iterations), "iterations_total": int(sol.total_iterations),
        "loop_status": ends_text(pairs),
        "time": float(sol.time),
    }
    data = {
        "mean": {"matrix": mean, "quat": quaternions(mean), "rotvec": Rotation.from_matrix(mean).as_rotvec()},
        "references": {
            "riemannian": {"quat": quaternions(riem[0]), "method": "gradient descent, scipy log/exp, g(d) = d²"},
            "discrete_minimiser": {"quat": quaternions(disc[0]),
                                   "method": f"gradient descent, scipy log/exp, g(d) = 4 n² sin²(d/2n), n = {n}"},
            "chordal": {"quat": quaternions(chordal), "method": "scipy Rotation.mean(weights)"},
        },
        "inputs": {"quat": quaternions(R), "weights": w, "distance_to_mean_deg": dists, "keys": inputs.keys},
        "chains": {"quat": chain_q, "note": "chain j runs from input j to the mean; null for zero weights"},
    }
    name = cfg.name or cfg.app
    headline = (f"{name}: mean of {int(active.sum())} rotations, n_links {n}: {a_riem:.3g}° from the Riemannian "
                f"mean, {a_disc:.3g}° from the discrete minimiser, {a_chord:.3g}° from the chordal mean; "
                f"{'in' if sol.unique else 'NOT shown in'} a ball of diameter π; raw σ in "
                f"[{raw['sigma_min']:.8g}, {raw['sigma_max']:.8g}], {sol.total_iterations} solves, {sol.time:.2f} s")
    pic = draw_picture(plot_karcher, R, w, mean, chains, {"Riemannian": riem[0], "chordal": chordal},
                        Path(folder) / "picture.png", title=f"{name} (karcher_mean): {status}", facts=facts)
    return result_fields(status, solver=solver_facts(pairs, cfg), iterations=sol.iterations,
                         certificate=certificate_fields(checks, raw, cfg), facts=facts, data=data,
                         rows=history_rows(pairs), app_time=sol.time, notes=notes, headline=headline, picture=pic)


def write_explore_outputs(res, cfg: RotationExploreConfig, inputs, folder: Path) -> dict:
    """``result.json`` fields and ``picture.png`` of an :class:`~singval.apps.rotations.ExploreResult`.

    Certified when our grid's borders lie on the geodesics between their corners (max angle to the
    curve <= ``certify.angle_tol_deg``, recomputed here) and the raw matrices of every cell's solve
    satisfy ``σmin >= 1 - certify.rtol``, ``max |σ - 1| <= certify.sigma_tol``, without flips.
    """
    C = np.asarray(inputs.rotations, dtype=float)
    ours, alexa = np.asarray(res.ours, dtype=float), np.asarray(res.alexa, dtype=float)
    W = np.asarray(res.weights, dtype=float)
    rows_, cols = ours.shape[:2]
    b_ours, b_alexa = border_deviation_deg(ours, C), border_deviation_deg(alexa, C)
    corner_cells = {(0, 0), (0, cols - 1), (rows_ - 1, 0), (rows_ - 1, cols - 1)}
    cells = [(r, c) for r in range(rows_) for c in range(cols) if (r, c) not in corner_cells]
    pairs = []
    for (r, c), s in zip(cells, res.solutions, strict=False):
        pairs += flat_results(s.results, f"cell {r},{c} ")
    main = [(s, r) for s, r in pairs if s.endswith("main")]
    raw = raw_sigma(r for _, r in main)
    # each cell against the independent minimiser of its discrete problem, and the Riemannian mean
    Wc = np.stack([W[r, c] for r, c in cells]) if cells else np.zeros((0, 4))
    if cells:
        disc, _, disc_ok = riemannian_means(C, Wc, n_links=cfg.n_links)
        riem, _, riem_ok = riemannian_means(C, Wc)
        ours_c = np.stack([ours[r, c] for r, c in cells])
        a_disc, a_riem = float(angle_deg(ours_c, disc).max()), float(angle_deg(ours_c, riem).max())
    else:
        a_disc = a_riem = 0.0
        disc_ok = riem_ok = True
    max_ours = max(b["curve_deg"] for b in b_ours.values())
    max_alexa = max(b["curve_deg"] for b in b_alexa.values())
    orth, det = orthogonality_error(ours)
    c = cfg.certify
    checks = {
        "border_curve_deg": check(max_ours, c.angle_tol_deg, what="max angle of our borders off the geodesic "
                                                                  "between their corners"),
        **sigma_checks(raw, cfg, with_sigma_tol=True),
        "orthogonality": check(max(orth, det), c.orthogonality_tol, what="saved grid: max |RᵀR - I|, |det - 1|"),
    }
    status, notes = status_and_notes(checks, pairs)
    if not (disc_ok and riem_ok):
        notes.append("an independent reference mean (gradient descent) did not converge")
    from singval.apps.rotations import enclosing_radius

    radius, _ = enclosing_radius(C)
    facts = {
        "shape": [rows_, cols], "n_links": cfg.n_links, "cells_solved": len(res.solutions),
        "border_ours_deg": b_ours, "border_alexa_deg": b_alexa,
        "max_border_curve_ours_deg": max_ours, "max_border_curve_alexa_deg": max_alexa,
        "max_border_slerp_ours_deg": max(b["slerp_deg"] for b in b_ours.values()),
        "max_border_slerp_alexa_deg": max(b["slerp_deg"] for b in b_alexa.values()),
        "max_angle_to_discrete_minimiser_deg": a_disc,
        "max_angle_to_riemannian_mean_deg": a_riem,
        "corners_in_ball_of_diameter_pi": bool(radius < np.pi / 2),
        "corners_enclosing_radius_deg": float(np.degrees(radius)),
        "raw_sigma_min": raw["sigma_min"], "raw_sigma_max": raw["sigma_max"], "raw_flips": raw["flips"],
        "loop_status": ends_text(pairs),
        "time": float(res.time),
        "app_reported": {"border_ours_deg": {k: vars(v) for k, v in res.border_ours.items()},
                         "border_alexa_deg": {k: vars(v) for k, v in res.border_alexa.items()}},
    }
    data = {"grids": {"ours_quat": quaternions(ours), "alexa_quat": quaternions(alexa), "weights": W,
                      "corners_quat": quaternions(C), "corner_order": list(_CORNER_NAMES)}}
    name = cfg.name or cfg.app
    headline = (f"{name}: {rows_}x{cols} grid, n_links {cfg.n_links}: borders off the geodesic, ours "
                f"{max_ours:.3g}°, Alexa {max_alexa:.3g}°; cells {a_disc:.3g}° from the discrete minimiser; raw σ in "
                f"[{raw['sigma_min']:.8g}, {raw['sigma_max']:.8g}], {res.iterations} solves, {res.time:.2f} s")
    pic = draw_picture(plot_explore, ours, alexa, b_ours, b_alexa, Path(folder) / "picture.png",
                        title=f"{name} (rotation_explore): {status}", n_links=cfg.n_links, tol_deg=c.angle_tol_deg)
    return result_fields(status, solver=solver_facts(pairs, cfg), iterations=res.iterations,
                         certificate=certificate_fields(checks, raw, cfg), facts=facts, data=data,
                         rows=history_rows(pairs), app_time=res.time, notes=notes, headline=headline, picture=pic)
