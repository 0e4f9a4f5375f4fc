"""Table 1 of the paper (§6.1, volumetric parameterisation onto a cube), reproduced on meshes shipped in
installed wheels: for each model, ``f_init`` (the closest bcd(k) map to the starting map, our analogue of
Aigerman & Lipman's ``f_aig``) and ``f_our`` (Dirichlet energy minimised under the same bound), the
re-anchoring iterations, the certified distortion and flips, and where the time went.

Energies: ``f = Σ_j |t_j| ||A_j||_F²`` with volumes normalised to sum 1, rest mesh scaled to unit volume,
target cube ``[-1/2, 1/2]³`` (volume 1): a volume-preserving similarity would have ``f = 3``. The paper's
values (12.5 → 11.0 for Max Planck) use another normalisation; what must hold is ``f_our < f_init``
under the same certified bound.

Writes ``results/table1.md``, ``results/table1.csv`` and ``results/table1_iterations.csv``.

    python benchmarks/table1.py                      # all models, SINGVAL_ADMM (long: see the .md for times)
    python benchmarks/table1.py --models sphere-s --solvers SINGVAL_ADMM,CLARABEL,SCS   # solver agreement
    python benchmarks/table1.py --quick              # the small ball only
"""

from __future__ import annotations

import argparse
import csv
import logging
import platform
import sys
import time
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

warnings.filterwarnings("ignore", message="The problem has an expression with dimension greater than 2")
warnings.filterwarnings("ignore", message="Solution may be inaccurate")

from csvrows import read_rows  # noqa: E402

from singval.apps.parameterization import parameterize  # noqa: E402
from singval.errors import SingvalError  # noqa: E402

#: name -> parameterize() arguments. k is chosen per model (measured): the smallest of the values
#: tried for which the phase-I finds a bcd(k) map, so that the bound is active.
MODELS: dict[str, dict] = {
    "sphere-s": dict(source="sphere", edge_length_fac=0.1, k=6.0),
    "sphere": dict(source="sphere", edge_length_fac=0.05, k=10.0),
    "sphere-40k": dict(source="sphere", edge_length_fac=0.025, k=10.0),
    # bunny-s: k = 20 fails at two corner tets (distortion ~40 after phase-I through the ladder); k = 40 completes
    "bunny-s": dict(source="bunny", max_faces=8000, edge_length_fac=0.1,
                    tetwild_options={"epsilon": 0.005, "coarsen": True}, k=40.0),
    "bunny": dict(source="bunny", edge_length_fac=0.05, k=20.0),
    # ~40k tets from the surface decimated to 15k of its 56k triangles: fTetWild on the full surface had not
    # finished after 22 min (4 CPU-min) at load 9-14, nor after 60 min at load 22-26; at edge 0.05 this gave
    # 18,912 tets (the wider envelope), at 0.038 22,647 tets (fTetWild 235 s at load 7), at 0.025 38,424, hence 0.023
    "bunny-40k": dict(source="bunny", max_faces=15000, edge_length_fac=0.023, tetwild_options={"epsilon": 0.002},
                      k=20.0),
    # bone: k = 20 stalls in phase-I, k = 40 makes Clarabel fail numerically there; k = 60 completes
    "bone": dict(source="bone", edge_length_fac=0.05, balance_steps=40, k=60.0),
    # cow.obj: fTetWild's boundary has genus 1 at edge 0.05 and 0.035 (the tail passes into the rump); repaired
    # (surface_repair.py) it is genus 0, but the sphere image of its thin tail has inverted triangles
    "cow": dict(source="cow", edge_length_fac=0.05, k=10.0),
    "airplane": dict(source="airplane", edge_length_fac=0.05, k=20.0),
    # organs of pyvista's bundled frog segmentation (singval/apps/parameterization/organs.py), surfaces
    # decimated to 10k triangles; edge lengths chosen for 25k (heart, brain, lung) and 40k+ tets (kidney, liver)
    "frog-heart": dict(source="frog-heart", max_faces=10000, edge_length_fac=0.028,
                       tetwild_options={"epsilon": 0.002}, k=20.0),
    "frog-kidney": dict(source="frog-kidney", max_faces=10000, edge_length_fac=0.0175,
                        tetwild_options={"epsilon": 0.002}, k=20.0),
    "frog-brain": dict(source="frog-brain", max_faces=10000, edge_length_fac=0.026,
                       tetwild_options={"epsilon": 0.002}, k=20.0),
    "frog-lung": dict(source="frog-lung", max_faces=10000, edge_length_fac=0.031,
                      tetwild_options={"epsilon": 0.002}, k=20.0),
    "frog-liver": dict(source="frog-liver", max_faces=10000, edge_length_fac=0.0175,
                       tetwild_options={"epsilon": 0.002}, k=20.0),
}

#: the models that complete on this machine (full bunny: fTetWild too slow, cow: its tail on the sphere; the organs
#: with --max-iters 1, see table1_notes.md)
DEFAULT_MODELS = ("sphere", "airplane", "bone", "bunny-s", "sphere-40k", "frog-heart", "frog-brain")

#: hand-written notes on how the rows were made and on the models that did not complete, appended to the table
NOTES = HERE / "table1_notes.md"

PAPER_MINUTES_40K = 28.0  # Max Planck, 40k tets, 3-4 iterations, MATLAB + YALMIP + MOSEK (one 3.5 GHz core)

COLUMNS = ["model", "solver", "phase1_solver", "status", "n_vertices", "n_tets", "k", "f_harmonic", "f_init", "f_our",
           "decrease_pct",
           "iterations", "init_iterations", "phase1_solves", "phase1_region_tets", "max_distortion", "flips",
           "fraction_at_k", "time_total_s", "time_prepare_s", "time_phase1_s", "time_init_compile_s",
           "time_init_solve_s", "time_our_compile_s", "time_our_solve_s", "load_start", "load_end", "max_iters",
           "error"]


def load() -> str:
    """The 1-minute load average (the machine is shared: every figure is reported with it)."""
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return ""


def run(name: str, solver: str, log: logging.Logger, phase1_solver: str | None = None,
        k: float | None = None, max_iters: int | None = None) -> tuple[dict, list[dict]]:
    args = dict(MODELS[name])
    if k is not None:
        args["k"] = k
    if max_iters is not None:
        args["max_iters"] = max_iters
    t0 = time.perf_counter()
    p1 = (phase1_solver or ("SINGVAL_ADMM" if solver == "SINGVAL_ADMM" else "CLARABEL")).upper()
    row = {"model": name, "solver": solver, "phase1_solver": p1, "k": args["k"], "load_start": load(),
           "max_iters": args.get("max_iters", "")}
    try:
        res = parameterize(solver=solver, name=name, phase1_solver=p1, **args)
    except SingvalError as exc:
        row.update(status=type(exc).__name__, error=str(exc)[:300], time_total_s=time.perf_counter() - t0,
                   load_end=load())
        log.warning("%s / %s failed: %s", name, solver, exc)
        return row, []
    e = res.extra
    tm = e["timing"]
    row.update(
        status=res.status, n_vertices=len(res.V), n_tets=len(res.T), f_harmonic=e["f_harmonic"], f_init=e["f_init"],
        f_our=e["f_our"], decrease_pct=100.0 * (e["f_init"] - e["f_our"]) / e["f_init"], iterations=e["iterations"],
        init_iterations=e["init_iterations"], phase1_solves=e["phase1_solves"],
        phase1_region_tets=max(e["phase1_region_tets"], default=0), max_distortion=e["max_distortion"],
        flips=e["flips"], fraction_at_k=e["fraction_within_1pct_of_k"], time_total_s=res.total_time,
        time_prepare_s=e["prepare_time"], time_phase1_s=e["phase1_time"],
        time_init_compile_s=tm.get("init", {}).get("compile", 0.0) + tm.get("init", {}).get("rewrite", 0.0),
        time_init_solve_s=tm.get("init", {}).get("solve", 0.0),
        time_our_compile_s=tm.get("dirichlet", {}).get("compile", 0.0) + tm.get("dirichlet", {}).get("rewrite", 0.0),
        time_our_solve_s=tm.get("dirichlet", {}).get("solve", 0.0), load_end=load(), error="")
    its = []
    for r in res.iterations:
        if "compile_time" in r:
            its.append({"model": name, "solver": solver, "stage": r.get("stage"), "phase": r.get("phase"),
                        "index": r.get("index"), "objective": r.get("objective"), "status": r.get("status"),
                        "max_distortion": r.get("max_distortion"), "flips": r.get("flips"),
                        "rewrite_s": r.get("rewrite_time"), "compile_s": r.get("compile_time"),
                        "solve_s": r.get("solve_time"), "solver_iterations": r.get("solver_iterations"),
                        "region_tets": r.get("region_tets")})
    log.info("%s / %s: %s, %d tets, k %g, f_init %.6f -> f_our %.6f (%d iterations), max distortion %.6f, %d flips, "
             "%.0f s", name, solver, res.status, len(res.T), args["k"], e["f_init"], e["f_our"], e["iterations"],
             e["max_distortion"], e["flips"], res.total_time)
    return row, its


def repair_parser(doc: str, model: str, variants: Iterable[str], out: str) -> argparse.ArgumentParser:
    """The command line of the benchmarks that run the cube repair on Table 1's models (phase1_solvers,
    phase1_crossover): ``--models``, ``--k``, ``--variants`` and ``--out`` (``results/<out>``)."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--models", default=model)
    ap.add_argument("--k", type=float, default=None, help="default: the model's k in table1.MODELS")
    ap.add_argument("--variants", default=",".join(variants))
    ap.add_argument("--out", default=str(HERE / "results" / out))
    return ap


def names(text: str) -> list[str]:
    """The comma-separated names of an option (blanks dropped)."""
    return [x.strip() for x in text.split(",") if x.strip()]


def fmt(v, nd=4):
    if isinstance(v, float):
        if not np.isfinite(v):
            return str(v)
        return f"{v:.{nd}f}" if abs(v) < 1e4 else f"{v:.3g}"
    return "" if v is None else str(v)


def markdown(rows: list[dict], wall: float, argv: list[str]) -> str:
    lines = ["# Table 1 reproduction: volumetric parameterisation onto a cube (paper §6.1)", "",
             f"Command: `python benchmarks/{Path(__file__).name} {' '.join(argv)}` — wall time {wall / 60:.1f} min "
             f"on {platform.machine()} / Python {platform.python_version()} (2 shared cores).", "",
             "f = Σ|t_j| ||A_j||² (volumes sum to 1; rest mesh scaled to unit volume; cube [-1/2, 1/2]³). "
             "f_init: closest bcd(k) map to the starting map (phase-I by local repair, then re-anchoring on "
             "Σ|t_j| ||A_j - A_j^start||²); f_our: Dirichlet energy under the same bcd(k) and boundary constraints, "
             "from f_init. Max distortion and flips are certified by SVD of the final positions.", "",
             "| model | solver | phase-I | #verts | #tets | k | f_init | f_our | decrease | #iter | max σmax/σmin | "
             "flips | status | time (s) | load |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        p1 = r.get("phase1_solver") or "CLARABEL"
        ld = f"{r.get('load_start') or ''}–{r.get('load_end') or ''}"
        if r.get("error"):
            lines.append(f"| {r['model']} | {r['solver']} | {p1} | | | {fmt(r['k'], 1)} | | | | | | | {r['status']} | "
                         f"{fmt(r.get('time_total_s'), 0)} | {ld} |")
            continue
        lines.append(f"| {r['model']} | {r['solver']} | {p1} | {r['n_vertices']} | {r['n_tets']} | {fmt(r['k'], 1)} | "
                     f"{fmt(r['f_init'])} | {fmt(r['f_our'])} | {fmt(r['decrease_pct'], 1)} % | {r['iterations']}"
                     f"{' (cap ' + str(r['max_iters']) + ')' if r.get('max_iters') else ''} | "
                     f"{fmt(r['max_distortion'], 6)} | {r['flips']} | {r['status']} | {fmt(r['time_total_s'], 0)} | "
                     f"{ld} |")
    lines += ["", "## Where the time went (seconds)", "",
              "| model | solver | phase-I solver | k | prepare (tets, sphere, cube layout) | phase-I | "
              "f_init compile | f_init solve | f_our compile | f_our solve | f_our solve per iteration |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("error"):
            continue
        per = r["time_our_solve_s"] / max(r["iterations"], 1)
        lines.append(f"| {r['model']} | {r['solver']} | {r.get('phase1_solver') or 'CLARABEL'} | {fmt(r['k'], 1)} | "
                     f"{fmt(r['time_prepare_s'], 1)} | {fmt(r['time_phase1_s'], 1)} | "
                     f"{fmt(r['time_init_compile_s'], 1)} | {fmt(r['time_init_solve_s'], 1)} | "
                     f"{fmt(r['time_our_compile_s'], 1)} | {fmt(r['time_our_solve_s'], 1)} | {fmt(per, 1)} |")
    big = [r for r in rows if not r.get("error") and r["n_tets"] >= 40000]
    if big:
        lines += ["", "## Against the paper's 28 min for Max Planck (40k tets)", ""]
        for r in big:
            opt = r["time_our_compile_s"] + r["time_our_solve_s"]
            lines.append(f"- {r['model']} ({r['n_tets']} tets, {r['solver']}): the Dirichlet stage (the paper's "
                         f"timed part) took {opt / 60:.1f} min = {opt / 60 / PAPER_MINUTES_40K:.2f} × 28 min; "
                         "the whole pipeline (tets cached, layout, phase-I, f_init, f_our) "
                         f"{r['time_total_s'] / 60:.1f} "
                         f"min = {r['time_total_s'] / 60 / PAPER_MINUTES_40K:.2f} × 28 min.")
    if NOTES.exists():
        lines += ["", NOTES.read_text().rstrip()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default=",".join(DEFAULT_MODELS),
                    help=f"comma-separated, from {', '.join(MODELS)} (default: the ones that complete here)")
    ap.add_argument("--solvers", default="SINGVAL_ADMM")
    ap.add_argument("--quick", action="store_true", help="the small ball only")
    ap.add_argument("--out", default=str(HERE / "results" / "table1"))
    ap.add_argument("--append", action="store_true", help="keep the other models' rows of an earlier run in --out")
    ap.add_argument("--phase1-solver", default=None,
                    help="solver of the regional phase-I (default: SINGVAL_ADMM after SINGVAL_ADMM, else CLARABEL)")
    ap.add_argument("--k", type=float, default=None, help="override every model's k")
    ap.add_argument("--max-iters", type=int, default=None,
                    help="most re-anchoring solves of f_our (parameterize's max_iters; default 20)")
    ns = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("singval.admm").setLevel(logging.WARNING)
    log = logging.getLogger("table1")
    models = ["sphere-s"] if ns.quick else [m.strip() for m in ns.models.split(",") if m.strip()]
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        ap.error(f"unknown model(s) {unknown}; known: {', '.join(MODELS)}")
    t0 = time.perf_counter()
    out = Path(ns.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = read_rows(out.with_suffix(".csv"), missing_ok=True) if ns.append else []
    its = read_rows(out.parent / (out.name + "_iterations.csv"), missing_ok=True) if ns.append else []
    for m in models:
        for s in [x.strip().upper() for x in ns.solvers.split(",") if x.strip()]:
            row, it = run(m, s, log, ns.phase1_solver, ns.k, ns.max_iters)
            key = (m, s, row["phase1_solver"], str(row["k"]))

            def same(r, key=key):
                return (r["model"], r["solver"], r.get("phase1_solver") or "CLARABEL", str(r.get("k"))) == key

            rows = [r for r in rows if not same(r)] + [row]
            its = [r for r in its if not same(r)] + [dict(r, phase1_solver=row["phase1_solver"], k=row["k"])
                                                     for r in it]
            _write(out, rows, its, time.perf_counter() - t0, argv)  # after every model: a kill loses one row
    print(out.with_suffix(".md").read_text())
    return 0


def _write(out: Path, rows: list[dict], its: list[dict], wall: float, argv: list[str]) -> None:
    with open(out.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    if its:
        with open(out.parent / (out.name + "_iterations.csv"), "w", newline="") as fh:
            # every key of every row (rows read back from an older file lack phase1_solver and k, and without them
            # in the header an --append run could not tell its model's old rows from the new: they piled up)
            w = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in its for k in r)), extrasaction="ignore")
            w.writeheader()
            w.writerows(its)
    out.with_suffix(".md").write_text(markdown(rows, wall, argv))


if __name__ == "__main__":
    raise SystemExit(main())
