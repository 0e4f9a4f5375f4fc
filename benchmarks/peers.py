"""Peers side by side: libigl's ARAP and SLIM on scale.py's twisted and bent bar, beside singval.

Same meshes, same handles (the bar's two end slices at their twist-and-bend positions), same start
map as ``benchmarks/scale.py``. libigl's ARAP (element energy, hard handles; no bound) and SLIM
(symmetric Dirichlet, flip-free, soft handles with libigl's default weight 1e5; no hard bound) are
iterated one step at a time until their energy changes by less than ``--rtol`` relative (at most
``--max-iters``). Each is certified like singval: max conformal distortion σmax/σmin and flips from
numpy's SVD of the final map. singval's bounded run (bcd(3), ``scale.run_size``: SINGVAL_ADMM to the
loop's own tolerance) is a method of the same run (``--methods ARAP,SLIM,singval``), each in its own
process one after the other, so the time ratios are of one run. Needs the ``bench`` extra
(``pip install 'singval[bench]'``).

    python benchmarks/peers.py --sizes 8k,60k,250k
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from csvrows import md_row, write_rows  # noqa: E402
from scale import SIZES, K, run_size, twist_bend  # noqa: E402


def distortion(V: np.ndarray, T: np.ndarray, U: np.ndarray) -> tuple[float, int, float]:
    """Max σmax/σmin over elements, flips (det <= 0), symmetric Dirichlet energy (volume-weighted)."""
    from singval.maps import SimplicialMap

    f = SimplicialMap(V, T, U0=U)
    A = f.differentials()
    s = np.linalg.svd(A, compute_uv=False)
    det = np.linalg.det(A)
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = float(np.sum(f.volumes * np.sum(s**2 + 1.0 / s**2, axis=1)))
        ratio = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    return float(ratio.max()), int(np.sum(det <= 0)), sd


def run_singval(size: str, k: float = K) -> dict:
    """singval's bounded run on the same bar (``scale.run_size``, bcd(``k``)), in the peers' row format."""
    r = run_size(size, 50, {}, k)  # all of scale.py's fields too (``scale.py --from-peers`` reads them back)
    return dict(r, method="singval", iterations=r["outer"], wall_s=r["total_s"], setup_s=r["build_s"])


def run_peer(size: str, method: str, rtol: float, max_iters: int, k: float = K) -> dict:
    if method == "singval":
        return run_singval(size, k)
    import igl

    from singval.mesh import bar

    mesh = bar(*SIZES[size])
    V, T = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.elements)
    U0 = twist_bend(V)
    b = np.flatnonzero((V[:, 0] <= V[:, 0].min() + 0.5) | (V[:, 0] >= V[:, 0].max() - 0.5)).astype(np.int32)
    bc = U0[b]
    t0 = time.perf_counter()
    if method == "ARAP":
        data = igl.ARAPData()
        data.energy = igl.ARAP_ENERGY_TYPE_ELEMENTS
        data.max_iter = 1
        igl.arap_precomputation(V, T.astype(np.int64), 3, b, data)
        U = U0.copy()

        def energy(U):
            from singval.maps import SimplicialMap

            A = SimplicialMap(V, T, U0=U).differentials()
            import singval as sv

            R = sv.project_to_rotations(A)
            return float(np.sum((A - R) ** 2))

        step = lambda U: igl.arap_solve(bc, data, U)  # noqa: E731
    else:
        data = igl.slim_precompute(np.asfortranarray(V), np.asfortranarray(T.astype(np.int32)),
                                   np.asfortranarray(U0), igl.MappingEnergyType.SYMMETRIC_DIRICHLET, b,
                                   np.asfortranarray(bc), 1e5)
        U = U0.copy()
        energy = lambda U: distortion(V, T, U)[2]  # noqa: E731
        step = lambda U: igl.slim_solve(data, 1)  # noqa: E731
    t_setup = time.perf_counter() - t0
    e_prev = energy(U)
    t_energy = 0.0
    it, converged = 0, False
    while it < max_iters and not converged:
        U = np.asarray(step(U), dtype=float)
        it += 1
        t1 = time.perf_counter()
        e = energy(U)
        t_energy += time.perf_counter() - t1  # the stopping test is ours, not the peer's: not timed
        converged = abs(e_prev - e) <= rtol * max(abs(e), 1e-300)
        e_prev = e
    wall = time.perf_counter() - t0 - t_energy
    dist, flips, _ = distortion(V, T, U)
    return dict(size=size, m=len(T), method=method, iterations=it, converged=converged, wall_s=wall,
                setup_s=t_setup, max_distortion=dist, flips=flips, handle_error=float(np.abs(U[b] - bc).max()),
                peak_rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, load=os.getloadavg()[0])


def table(rows: list[dict]) -> str:
    lines = ["| tets | method | bound | iterations | converged | wall s | / SLIM | max conformal distortion | flips | "
             "max handle error | peak RSS GiB | load |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    order = {"ARAP": 0, "SLIM": 1, "singval": 2}
    for size in sorted({r["size"] for r in rows}, key=lambda s: SIZES[s][0]):
        here = sorted((r for r in rows if r["size"] == size), key=lambda r: order.get(r["method"], 3))
        slim = next((float(r["wall_s"]) for r in here if r["method"] == "SLIM"), float("nan"))
        for r in here:
            ours = r["method"] == "singval"
            name = "singval SINGVAL_ADMM" if ours else f"libigl {r['method']}"
            bound = f"bcd({float(r.get('k') or K):g}), certified {r['certified']}" if ours else "none"
            lines.append(md_row(r["m"], name, bound, r["iterations"], r["converged"], f"{float(r['wall_s']):.1f}",
                                f"{float(r['wall_s']) / slim:.2f}x", f"{float(r['max_distortion']):.4f}", r["flips"],
                                f"{float(r['handle_error']):.1e}", f"{float(r['peak_rss_gib']):.2f}",
                                f"{float(r['load']):.1f}"))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="8k,60k")
    ap.add_argument("--methods", default="ARAP,SLIM,singval")
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--max-iters", type=int, default=100)
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--k", type=float, default=K, help="singval's bcd bound (scale.py's: 3, which this bar never "
                    "reaches; below SLIM's max distortion, ~1.8, the bound binds and the ADMM runs)")
    ap.add_argument("--out", default=str(HERE / "results" / "peers"))
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(run_peer(args.worker[0], args.worker[1], args.rtol, args.max_iters, args.k)))
        return
    out = Path(args.out)
    rows: list[dict] = []
    for size in args.sizes.split(","):
        for method in args.methods.split(","):
            print(f"[peers] {size} {method} ...", file=sys.stderr, flush=True)
            cmd = [sys.executable, __file__, "--worker", size, method, "--rtol", str(args.rtol),
                   "--max-iters", str(args.max_iters), "--k", str(args.k)]
            try:
                done = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout, check=True)
            except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
                print(f"    failed: {exc}", file=sys.stderr, flush=True)
                continue
            row = json.loads(done.stdout.strip().splitlines()[-1])
            rows = [r for r in rows if (r["size"], r["method"]) != (size, method)] + [row]
            write_rows(out.with_suffix(".csv"), rows)  # after every run: a later failure keeps the rows
    text = ("# peers: libigl ARAP and SLIM beside singval on the twisted and bent bar\n\n"
            f"Same meshes, handles and start map as `scale.py`; peers iterated until their energy changes by "
            f"< {args.rtol:g} relative (at most {args.max_iters} iterations); distortion and flips by numpy SVD "
            "of each final map. Wall s: the peers' pre-computation and iterations; singval's `sv.solve` (its "
            "CVXPY problem's build is not counted: `setup_s` in the CSV). Each method in its own process, one "
            "after the other, in one run. 2 cores shared with other jobs (load "
            "column). Command: `python benchmarks/peers.py " + " ".join(sys.argv[1:]) + "`\n\n"
            + table(rows) + "\n")
    out.with_suffix(".md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
