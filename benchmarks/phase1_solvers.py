"""Phase-I of the cube parameterisation, Clarabel against SINGVAL_ADMM's own phase-I (with the compiled slack
step, and with the numpy one), on the same starting map of one model: time, regional solves, verdict.

Each variant runs :func:`singval.apps.parameterization.repair.repair` (the local repair that
``parameterize`` runs before ``f_init``) from the model's starting map (tets from the cache, as
``benchmarks/table1.py`` makes them); the result is certified by SVD (max σmax/σmin, flips). One process,
the variants one after the other, the 1-minute load beside each. Writes ``results/phase1_solvers.md``/``.csv``.

    python benchmarks/phase1_solvers.py --models frog-heart --k 20 --append
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from csvrows import error_lines, md_row, read_rows, write_results  # noqa: E402
from table1 import MODELS, load, names, repair_parser  # noqa: E402

from singval.apps.parameterization import prepare  # noqa: E402
from singval.apps.parameterization.repair import repair  # noqa: E402
from singval.errors import SingvalError  # noqa: E402
from singval.mesh import element_differentials  # noqa: E402
from singval.solvers.admm import phase1, phase1_kernels  # noqa: E402

#: name -> (repair solver, its options, compiled slack step)
VARIANTS = {
    "clarabel": ("CLARABEL", None, True),
    "admm": ("SINGVAL_ADMM", {"phase1_solver": "SINGVAL_ADMM"}, True),
    "admm-numpy-slack": ("SINGVAL_ADMM", {"phase1_solver": "SINGVAL_ADMM"}, False),
}
COLUMNS = ["model", "n_tets", "k", "variant", "status", "time_s", "solves", "max_region_tets", "max_distortion",
           "flips", "error", "load_start", "load_end"]


def run(name: str, k: float, variant: str, prep) -> dict:
    solver, opts, compiled = VARIANTS[variant]
    verts, axes, vals = prep.boundary.constraints()
    row = {"model": name, "n_tets": len(prep.T), "k": k, "variant": variant, "load_start": load()}
    real = phase1_kernels.prox_slack_min3
    if not compiled:
        phase1_kernels.prox_slack_min3 = phase1.prox_slack_min  # the numpy reference in the same loop
    t0 = time.perf_counter()
    try:
        U, info = repair(prep.V, prep.T, prep.U_harmonic, k, (verts, axes, vals), solver=solver, solver_options=opts)
    except SingvalError as exc:
        row.update(status=type(exc).__name__, time_s=time.perf_counter() - t0, error=str(exc)[:200], load_end=load())
        return row
    finally:
        phase1_kernels.prox_slack_min3 = real
    A = element_differentials(prep.V, prep.T, U)
    s = np.linalg.svd(A, compute_uv=False)
    row.update(status="ok", time_s=time.perf_counter() - t0, solves=info["solves"],
               max_region_tets=max(info["region_tets"], default=0), max_distortion=float(np.max(s[:, 0] / s[:, -1])),
               flips=int(np.sum(np.linalg.det(A) <= 0)), error="", load_end=load())
    return row


def markdown(rows: list[dict], argv: list[str]) -> str:
    lines = ["# Phase-I of the parameterisation: Clarabel vs SINGVAL_ADMM's phase-I", "",
             f"Command: `python benchmarks/{Path(__file__).name} {' '.join(argv)}` (rows merged with `--append`). "
             "The local repair from the model's starting map; max σmax/σmin and flips by SVD of the result.", "",
             "| model | #tets | k | variant | status | time (s) | regional solves | largest region | max σmax/σmin | "
             "flips | load |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md = f"{float(r['max_distortion']):.4f}" if r.get("max_distortion") not in (None, "") else ""
        lines.append(md_row(r["model"], r["n_tets"], r["k"], r["variant"], r["status"], f"{float(r['time_s']):.1f}",
                            r.get("solves", ""), r.get("max_region_tets", ""), md, r.get("flips", ""),
                            f"{r['load_start']}–{r['load_end']}"))
    lines += error_lines(rows, "{model} / {variant}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = repair_parser(__doc__, "frog-heart", VARIANTS, "phase1_solvers")
    ap.add_argument("--append", action="store_true")
    ns = ap.parse_args(argv)
    out = Path(ns.out)
    rows = read_rows(out.with_suffix(".csv"), missing_ok=True) if ns.append else []
    for m in names(ns.models):
        args = dict(MODELS[m])
        k = ns.k or args.pop("k")
        args.pop("k", None)
        prep = prepare(args.pop("source"), name=m, **args)
        for v in names(ns.variants):
            row = run(m, k, v, prep)
            print(row, flush=True)
            rows = [r for r in rows if (r["model"], float(r["k"]), r["variant"]) != (m, k, v)] + [row]
            write_results(out, rows, markdown(rows, argv), COLUMNS)
    print(out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
