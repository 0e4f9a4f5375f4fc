"""Starting maps of the cube parameterisation, measured per model: flips and distortion of each variant.

For each model (tets from the cache, as ``benchmarks/table1.py`` makes them) and each variant of the
starting map — interior extension (``harmonic``, ``ball``, ``asap`` with a number of steps) × area balancing
of the sphere image (``balance_steps``) × the cube layout's ``snap`` — the flips, the worst and
99th-percentile conformal distortion ``σmax/σmin`` of the non-flipped tets, how many tets exceed 20 and 40
(what phase-I must repair), and the rest mesh's quality after the layout's refinement (smallest, and tets
below 0.1; :func:`singval.apps.parameterization.quality.tet_quality`). Writes ``results/start_maps.md``, ``.csv``.

    python benchmarks/start_maps.py --models bunny-s,bone --append
    python benchmarks/start_maps.py --models bunny-s --balance 0 --snap 0.15,0.3 --inits asap30 --append
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from csvrows import read_rows, write_results  # noqa: E402
from table1 import MODELS, load  # noqa: E402

from singval.apps.parameterization.prepare import _tets_and_layout, initial_map  # noqa: E402
from singval.apps.parameterization.quality import tet_quality  # noqa: E402
from singval.apps.parameterization.sources import check_genus0, decimate, load_source  # noqa: E402
from singval.maps import SimplicialMap  # noqa: E402

INITS = {"harmonic": ("harmonic", 0), "ball": ("ball", 0), "asap5": ("asap", 5), "asap30": ("asap", 30)}
COLUMNS = ["model", "n_tets", "balance_steps", "snap", "init", "asap_iters", "flips", "worst", "p99", "over_20",
           "over_40", "min_quality", "quality_below_0.1", "time_s", "load"]


def figures(fmap: SimplicialMap, U: np.ndarray) -> dict:
    A = fmap.differentials(U)
    s = np.linalg.svd(A, compute_uv=False)
    det = np.linalg.det(A)
    ok = det > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = s[ok, 0] / s[ok, -1]
    return {"flips": int((~ok).sum()), "worst": float(dist.max(initial=1.0)),
            "p99": float(np.percentile(dist, 99)) if dist.size else float("nan"),
            "over_20": int((dist > 20).sum() + (~ok).sum()), "over_40": int((dist > 40).sum() + (~ok).sum())}


def measure(name: str, balances: list[int], snaps: list[float], inits: list[str]) -> list[dict]:
    args = dict(MODELS[name])
    src = load_source(args["source"], name=name)
    check_genus0(src.V, src.F, name)
    if args.get("max_faces"):
        src = decimate(src, args["max_faces"])
    rows = []
    for bal in balances:
        for snap in snaps:
            t0 = time.perf_counter()
            (V, T, _S, cb, *_), _ = _tets_and_layout(src, args["edge_length_fac"], args.get("tetwild_options"), bal,
                                                     cache=True, cache_dir=None, snap=snap)
            fmap = SimplicialMap(V, T)
            q = tet_quality(V, T)
            for key in inits:
                init, iters = INITS[key]
                t1 = time.perf_counter()
                U = initial_map(fmap, cb, mode=init, asap_iters=iters)
                rows.append({"model": name, "n_tets": len(T), "balance_steps": bal, "snap": snap, "init": init,
                             "asap_iters": iters, **figures(fmap, U), "min_quality": float(q.min()),
                             "quality_below_0.1": int(np.sum(q < 0.1)),
                             "time_s": time.perf_counter() - t1 + (t1 - t0), "load": load()})
                print(rows[-1], flush=True)
    return rows


def markdown(rows: list[dict], argv: list[str]) -> str:
    lines = ["# Starting maps onto the cube: flips and conformal distortion per variant", "",
             f"Command: `python benchmarks/{Path(__file__).name} {' '.join(argv)}` (rows merged with `--append`). "
             "worst / p99: σmax/σmin of the non-flipped tets; > 20, > 40: tets above that bound (flips included). "
             "min q / q < 0.1: rest tet quality after the layout's refinement (1 = regular; empty: not measured). "
             "Default of `parameterize`: asap (30 steps), balance_steps 0, snap 0.3 (0.15 before).", "",
             "| model | #tets | balance steps | snap | init | flips | worst | p99 | > 20 | > 40 | min q | q < 0.1 | "
             "time (s) | load |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        init = r["init"] + (f" ({r['asap_iters']})" if r["init"] == "asap" else "")
        mq = f"{float(r['min_quality']):.2g}" if r.get("min_quality") not in (None, "") else ""
        lines.append(f"| {r['model']} | {r['n_tets']} | {r['balance_steps']} | {r.get('snap') or '0.15'} | {init} | "
                     f"{r['flips']} | {float(r['worst']):.3g} | {float(r['p99']):.3g} | {r['over_20']} | "
                     f"{r['over_40']} | {mq} | {r.get('quality_below_0.1', '')} | {float(r['time_s']):.1f} | "
                     f"{r['load']} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="sphere,bunny-s,bone,airplane")
    ap.add_argument("--balance", default="0,40", help="balance_steps values")
    ap.add_argument("--snap", default="0.3", help="cube-layout snap values (0.15: the former default)")
    ap.add_argument("--inits", default=",".join(INITS), help=f"starting maps, from {', '.join(INITS)}")
    ap.add_argument("--out", default=str(HERE / "results" / "start_maps"))
    ap.add_argument("--append", action="store_true")
    ns = ap.parse_args(argv)
    out = Path(ns.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = read_rows(out.with_suffix(".csv"), missing_ok=True) if ns.append else []
    for m in [x.strip() for x in ns.models.split(",") if x.strip()]:
        snaps = [float(x) for x in ns.snap.split(",")]
        new = measure(m, [int(b) for b in ns.balance.split(",")], snaps, [x.strip() for x in ns.inits.split(",")])
        keys = {(r["balance_steps"], r["snap"], r["init"], r["asap_iters"]) for r in new}

        def same(r, m=m, keys=keys):
            return r["model"] == m and (int(r["balance_steps"]), float(r.get("snap") or 0.15), r["init"],
                                        int(r["asap_iters"])) in keys

        rows = [r for r in rows if not same(r)] + new
        write_results(out, rows, markdown(rows, argv), COLUMNS)
    print(out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
