"""Non-rigid ICP benchmark (paper §6.2, Figures 5–9): bsi-ICP vs the baseline vs trimesh's nricp_amberg.

Pairs with ground truth are built offline (``singval.apps.nonrigid_icp.pairs``): sources from
installed wheels (pymeshlab's bone/cow/bunny sample meshes, pyvista's sphere); targets are the
source resampled (isotropic remeshing), with a missing part, bent / twisted / displaced by a
smooth random field, moved rigidly, plus noise. Every method starts from the same rigid
alignment and uses the same enclosing tet mesh, correspondences and λ_s.

Per (pair, method): fit error (RMS target → Φ(S) distance), mean/max correspondence error
against the ground truth, Hausdorff distance (observed part of Φ(S) ↔ target), max / mean
isometric distortion and flipped tets of the volumetric map, certificate, time. All lengths
are relative to the source's bounding-box diagonal (%).

Writes ``results/icp.md``, ``results/icp.csv``, ``results/icp.png`` (Figure 6 style),
``results/icp.fig5-<pair>.png`` (Figure 5 style: bsi vs baseline) and
``results/icp.fig9-<pair>.png`` (Figure 9 style sequences).

    python benchmarks/icp.py                  # full run (10 pairs, 3 methods, Clarabel check on 2)
    python benchmarks/icp.py --quick          # smoke run (2 small pairs, no pictures)
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

warnings.filterwarnings("ignore", message="The problem has an expression with dimension greater than 2")
warnings.filterwarnings("ignore", message="You are solving a parameterized problem that is not DPP")

from csvrows import write_rows  # noqa: E402

from singval.apps.nonrigid_icp import (  # noqa: E402
    correspondence_error,
    hausdorff,
    isometric_distortion,
    make_pair,
    register_surfaces,
    rigid_align,
)
from singval.apps.nonrigid_icp.amberg import amberg_available  # noqa: E402
from singval.apps.nonrigid_icp.figures import plot_distortion_summary  # noqa: E402
from singval.apps.nonrigid_icp.geometry import bbox_diagonal  # noqa: E402

PAIRS = [("bone", "bend"), ("bone", "twist"), ("bone", "random"),
         ("cow", "bend"), ("cow", "twist"), ("cow", "random"),
         ("bunny", "bend"), ("bunny", "random"),
         ("bunny", "twist"), ("sphere", "random")]
QUICK_PAIRS = [("bone", "bend"), ("sphere", "random")]

#: common settings of every method (bsi and baseline share the fit, λ_s and iteration counts)
COMMON = dict(k_max=1.5, delta=0.05, extra_iterations=5, inner_iterations=2, lambda_s=1e-3, max_tets=3000)
#: the baseline's rigidity floor in the "soft" variant (the main baseline floors at 1e-4)
SOFT_LAMBDA_R_MIN = 1e-6
SOFT_DELTA_R = 4.0
#: a sphere's rigid alignment is ambiguous (every rotation fits): its pairs get a translation only
POSE = {"sphere": dict(rotation_deg=0.0)}


def evaluate(pair, res, diag: float, elapsed: float, method: str, solver: str) -> dict:
    ce = correspondence_error(res.deformed, pair.truth) / diag
    SF = pair.source[1]
    TV, TF = pair.target
    hd = hausdorff(res.deformed, SF, TV, TF, a_mask=pair.observed) / diag
    hd_core = hausdorff(res.deformed, SF, TV, TF, a_mask=core_mask(pair, diag)) / diag
    gt = isometric_distortion(res.map.V, res.map.T, pair.deformation(res.map.V))
    last = res.history[-1]
    return {
        "pair": pair.name, "method": method, "solver": solver,
        "fit_rms_pct": 100 * last["fit_rms"] / diag,
        "corr_mean_pct": 100 * float(ce.mean()), "corr_max_pct": 100 * float(ce.max()),
        "corr_observed_mean_pct": 100 * float(ce[pair.observed].mean()),
        "hausdorff_pct": 100 * hd, "hausdorff_core_pct": 100 * hd_core,
        "max_distortion": res.distortion.max, "mean_distortion": res.distortion.mean,
        "flips": res.distortion.flips, "certified": res.certified, "k_max": res.k_max,
        "gt_distortion": gt.max, "gt_flips": gt.flips,
        "time_s": elapsed, "n_tets": int(len(res.map.T)), "n_source": int(len(pair.source[0])),
        "n_target": int(len(TV)), "iterations": len(res.history) - 1,
        "solver_iterations": int(sum(r.get("solver_iterations") or 0 for r in res.history)),
        "solve_time_s": float(sum(r.get("solve_time") or 0 for r in res.history)),
    }


def core_mask(pair, diag: float, margin: float = 0.05) -> np.ndarray:
    """Observed source vertices farther than ``margin`` × diagonal (at rest) from any unobserved one."""
    from scipy.spatial import cKDTree

    SV = pair.source[0]
    if pair.observed.all():
        return pair.observed.copy()
    d, _ = cKDTree(SV[~pair.observed]).query(SV)
    return pair.observed & (d >= margin * diag)


def fmt(v, nd=3) -> str:
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        if not np.isfinite(v):
            return "inf"
        return f"{v:.{nd}g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--pairs", nargs="*", help="e.g. bone:bend cow:twist")
    ap.add_argument("--clarabel", type=int, default=2, help="pairs on which bsi also runs with CLARABEL")
    ap.add_argument("--no-pictures", action="store_true")
    ap.add_argument("--out", default=str(HERE / "results"))
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = [tuple(p.split(":")) for p in args.pairs] if args.pairs else (QUICK_PAIRS if args.quick else PAIRS)
    common = dict(COMMON)
    if args.quick:
        common.update(max_tets=800, extra_iterations=1)
    amberg_ok, amberg_detail = amberg_available()
    methods = ["bsi", "baseline"] + (["amberg"] if amberg_ok else [])
    if not amberg_ok:
        print(f"trimesh comparison skipped: {amberg_detail}", flush=True)
    t_all = time.perf_counter()
    rows: list[dict] = []
    histories: dict = {}
    for ip, (src, dfm) in enumerate(pairs):
        pair = make_pair(src, dfm, seed=ip, **POSE.get(src, {}))
        diag = bbox_diagonal(pair.source[0])
        t0 = time.perf_counter()
        X = rigid_align(*pair.source, *pair.target)
        t_rigid = time.perf_counter() - t0
        rig = correspondence_error(X.apply(pair.source[0]), pair.truth) / diag
        print(f"{pair.name}: {pair.info['n_source_vertices']} source / {pair.info['n_target_vertices']} target "
              f"vertices, rigid alignment {t_rigid:.1f}s, corr mean {100 * rig.mean():.2f}%", flush=True)
        results = {}
        runs = [(m, None, {}) for m in methods]
        runs.insert(2, ("baseline", None, {"lambda_r_min": SOFT_LAMBDA_R_MIN, "delta_r": SOFT_DELTA_R}))
        if ip < args.clarabel:
            runs.append(("bsi", "CLARABEL", {}))
        for method, solver, over in runs:
            t0 = time.perf_counter()
            res = register_surfaces(pair.source, pair.target, method=method, rigid=X, solver=solver,
                                    **{**common, **over})
            elapsed = time.perf_counter() - t0 + t_rigid
            label = method if solver is None else f"{method}[{solver}]"
            if over:
                label = "baseline-soft"
            row = evaluate(pair, res, diag, elapsed, label, res.map.solver)
            row["rigid_corr_mean_pct"] = 100 * float(rig.mean())
            rows.append(row)
            results[label] = res
            histories[f"{pair.name}/{label}"] = [{k: v for k, v in h.items() if not isinstance(v, (list, dict))}
                                                 for h in res.history]
            print(f"  {label:16s} fit {row['fit_rms_pct']:.3f}%  corr {row['corr_mean_pct']:.2f}/"
                  f"{row['corr_max_pct']:.2f}%  hd {row['hausdorff_pct']:.2f}%  dist {row['max_distortion']:.3f}"
                  f"/{row['mean_distortion']:.3f}  flips {row['flips']}  cert {row['certified']}  "
                  f"{elapsed:.1f}s", flush=True)
        if not args.no_pictures and not args.quick and ip in (0, 1, 3):
            try:
                hi = max(r.distortion.max for r in results.values() if np.isfinite(r.distortion.max))
                clim = (1.0, float(min(max(hi, 1.5), 5.0)))
                from singval.apps.nonrigid_icp.figures import face_distortion
                from singval.viz import render_surfaces

                b, base = results["bsi"], results["baseline"]
                SV, SF = pair.source
                render_surfaces([(SV, SF), (b.deformed, SF), (b.map.U, b.map.T), (base.deformed, SF),
                                 (base.map.U, base.map.T), pair.target],
                                out / f"icp.fig5-{pair.name}.png",
                                cell_scalars=[None, face_distortion(b), b.distortion.per_element,
                                              face_distortion(base), base.distortion.per_element, None],
                                scalar_name="distortion", clim=clim, show_edges=False,
                                titles=["source", f"bsi-ICP (max {b.distortion.max:.2f})", "bsi volume",
                                        f"baseline (max {base.distortion.max:.2f}, {base.distortion.flips} flips)",
                                        "baseline volume", "target"])
                b.render_sequence(out / f"icp.fig9-{pair.name}-bsi.png", steps=6, clim=clim)
                base.render_sequence(out / f"icp.fig9-{pair.name}-baseline.png", steps=6, clim=clim)
            except Exception as exc:  # noqa: BLE001 - pictures are optional
                print(f"  pictures skipped: {exc}", flush=True)
    total = time.perf_counter() - t_all
    write(out, rows, histories, total, args, common, methods, amberg_detail)
    plot_distortion_summary([r for r in rows if "[" not in r["method"]], out / "icp.png",
                            methods=[m for m in ("bsi", "baseline", "baseline-soft", "amberg")
                                     if any(r["method"] == m for r in rows)],
                            title="Isometric distortion (solid max, dashed mean) and flipped tets per pair")
    print(f"total {total:.0f}s", flush=True)


def write(out: Path, rows: list[dict], histories: dict, total: float, args, common: dict, methods: list[str],
          amberg_detail: str) -> None:
    import cvxpy
    import scipy

    write_rows(out / "icp.csv", rows, list(rows[0]))
    (out / "icp.json").write_text(json.dumps({"rows": rows, "histories": histories}, indent=1, default=float))
    cmd = "python benchmarks/icp.py" + (" --quick" if args.quick else "")
    L = ["# Non-rigid ICP benchmark (paper §6.2)", "",
         f"Command: `{cmd}`", "",
         f"Machine: {platform.machine()}, {platform.system()}, Python {platform.python_version()}, "
         f"cvxpy {cvxpy.__version__}, scipy {scipy.__version__}, {amberg_detail}; "
         f"total {total:.0f} s ({total / 60:.1f} min) on 2 shared cores.", "",
         "Settings shared by all methods: " + ", ".join(f"{k}={v}" for k, v in common.items()) +
         "; point-to-plane fit (10% point-to-point), both directions, boundary/normal (60°)/distance (10% of "
         f"the diagonal) rejection; voxel enclosing mesh (≤ {common['max_tets']} tets); same rigid alignment; "
         "sphere pairs without rotation (a sphere's rotation is not observable). Baseline: λ_r 1 → 1e-4 "
         f"(δ = 2). bsi-ICP: k = 1.05, 1.10, … 1.5 then {common['extra_iterations']} more steps, "
         f"{common['inner_iterations']} re-anchoring solves each, "
         "SINGVAL_ADMM unless marked. trimesh: `nricp_amberg` defaults; its volumetric map is the "
         "least-squares map of the same tet mesh onto its surface result.", "",
         "Lengths in % of the source's bounding-box diagonal. fit = RMS target → Φ(S); corr = |Φ(p) − Ψ(p)| "
         "over all source vertices (mean / max); hd = Hausdorff between the observed part of Φ(S) and the "
         "target; hd core = the same without the observed vertices within 5% of the diagonal of the missing "
         "part (the rim, where every method extrapolates into the hole); distortion = max(σmax/s, s/σmin) "
         "with the best global s; GT = the true deformation's own distortion on the same tet mesh; "
         f"baseline-soft = the baseline with λ_r^min = {SOFT_LAMBDA_R_MIN:g} and δ = {SOFT_DELTA_R:g} (the floor "
         "reached after 10 iterations).", "",
         "| pair | method | fit | corr mean | corr max | hd | hd core | max dist. | mean dist. | flips | certified "
         "bsi(1.5) | time (s) | tets | GT dist. |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['pair']} | {r['method']} | {fmt(r['fit_rms_pct'])} | {fmt(r['corr_mean_pct'])} | "
                 f"{fmt(r['corr_max_pct'])} | {fmt(r['hausdorff_pct'])} | {fmt(r['hausdorff_core_pct'])} | "
                 f"{fmt(r['max_distortion'], 4)} | "
                 f"{fmt(r['mean_distortion'], 4)} | {r['flips']} | {fmt(r['certified'])} | {r['time_s']:.1f} | "
                 f"{r['n_tets']} | {fmt(r['gt_distortion'])} |")
    L += ["", "## Checks (the issue's \"must show\")", ""]
    by = {(r["pair"], r["method"]): r for r in rows}
    pairs = list(dict.fromkeys(r["pair"] for r in rows))
    ok_all = True
    for p in pairs:
        b, base = by.get((p, "bsi")), by.get((p, "baseline"))
        if b is None or base is None:
            continue
        fit_ratio = b["fit_rms_pct"] / base["fit_rms_pct"]
        corr_ratio = b["corr_mean_pct"] / base["corr_mean_pct"]
        ok = b["max_distortion"] <= b["k_max"] * (1 + 1e-4) and b["flips"] == 0 and b["certified"] \
            and fit_ratio <= 1.5 and corr_ratio <= 1.5
        ok_all &= ok
        L.append(f"- {p}: bsi max distortion {b['max_distortion']:.4f} ≤ {b['k_max']}, flips {b['flips']}, "
                 f"fit ratio bsi/baseline {fit_ratio:.2f}, corr ratio {corr_ratio:.2f}; baseline max distortion "
                 f"{base['max_distortion']:.3f}, flips {base['flips']} → {'OK' if ok else '**FAILED**'}")
    times = [r["time_s"] for r in rows if r["method"] == "bsi"]
    if times:
        L += ["", f"All pairs pass: {'yes' if ok_all else '**no**'}. bsi-ICP time per pair: median "
                  f"{np.median(times):.0f} s, max {max(times):.0f} s (paper: < 20 min per anatomical pair, "
                  "MATLAB + YALMIP + MOSEK on one 3.5 GHz core; the paper does not give the tet counts)."]
    clar = [r for r in rows if r["method"] == "bsi[CLARABEL]"]
    if clar:
        L += ["", "## Solver: SINGVAL_ADMM vs CLARABEL for bsi-ICP", "",
              "| pair | solver | fit | corr mean | max dist. | flips | solver iterations | solve time (s) | "
              "total (s) |", "|---|---|---|---|---|---|---|---|---|"]
        for c in clar:
            a = by[(c["pair"], "bsi")]
            for r in (a, c):
                L.append(f"| {r['pair']} | {r['solver']} | {fmt(r['fit_rms_pct'])} | {fmt(r['corr_mean_pct'])} | "
                         f"{fmt(r['max_distortion'], 5)} | {r['flips']} | {r['solver_iterations']} | "
                         f"{r['solve_time_s']:.1f} | {r['time_s']:.1f} |")
    (out / "icp.md").write_text("\n".join(L) + "\n")


if __name__ == "__main__":
    main()
