"""First picture of ``singval view`` in a browser, by run-folder size (issue 19's target: <= 3 s at 45k tets).

For each size, a run folder of a twisted bar is written with the project's writers (no solve:
``tests/view/bigrun.py``), ``singval view`` is started as a process, headless Chromium (Debian's) opens the
page and the canvas is polled until it is drawn. Reports the server start (process start to the URL line),
the page to first picture, and both together, with the machine's load. Writes
``benchmarks/results/view_first_picture.md``.

    python benchmarks/view_first_picture.py [--repeats 3] [--sizes 1k,45k]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.view.bigrun import make_big_run  # noqa: E402
from tests.view.browser import chromium_path, first_picture, launch  # noqa: E402

SIZES = {"1k": (11, 5, 5), "10k": (36, 9, 7), "45k": (76, 11, 11)}  # vertex grids: 960, 10,080, 45,000 tets
OUT = ROOT / "benchmarks" / "results" / "view_first_picture.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", default="1k,45k")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    exe = chromium_path()
    if exe is None:
        print("no Chromium (apt-get install chromium)", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    rows = []
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        browser = launch(pw, exe)
        for size in args.sizes.split(","):
            folder = make_big_run(Path(tmp) / size, SIZES[size])
            n_tets = 6 * (SIZES[size][0] - 1) * (SIZES[size][1] - 1) * (SIZES[size][2] - 1)
            mb = (folder / "mesh.vtu").stat().st_size / 2**20
            for i in range(args.repeats):
                load = os.getloadavg()[0]
                t = first_picture(folder, browser)
                rows.append((size, n_tets, mb, i + 1, t, load))
                print(f"{size}: {n_tets} tets, run {i + 1}: server {t['server_ready']:.2f} s, page -> picture "
                      f"{t['page_to_picture']:.2f} s (Chromium CPU {t['chromium_cpu']:.2f} s), "
                      f"total {t['total']:.2f} s (load {load:.1f})", flush=True)
        browser.close()
    lines = [
        "# `singval view`: first picture in the browser",
        "",
        "Run folders of a twisted bar (generated map, cell fields by numpy SVD, written with `singval.mesh.save`);",
        "`singval view FOLDER --no-browser --port 0` as a process, Debian's headless Chromium (SwiftShader WebGL,",
        "vtk.js rendering in the page) driven by playwright; the canvas is polled until > 1 % of it is drawn.",
        "`server` = process start to the printed URL (imports, reading mesh.vtu, boundary surface);",
        "`page` = page request to first picture (trame's JS, the scene sent over the websocket, WebGL draw);",
        "`Chromium CPU` = CPU seconds of all Chromium processes over that span (incl. the test's screenshot polling",
        "every 0.2 s and SwiftShader's software WebGL): on a loaded machine the least load-dependent figure.",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores **shared with other sessions** (load = 1-min "
        f"load average when each run started), Python {platform.python_version()}. Run time "
        f"{time.perf_counter() - t_start:.0f} s.",
        "",
        f"Command: `python benchmarks/view_first_picture.py --repeats {args.repeats} --sizes {args.sizes}`",
        "",
        "| size | tets | mesh.vtu MiB | run | server s | page → picture s | Chromium CPU s | total s | load |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for size, n, mb, i, t, load in rows:
        lines.append(f"| {size} | {n:,} | {mb:.1f} | {i} | {t['server_ready']:.2f} | {t['page_to_picture']:.2f} | "
                     f"{t['chromium_cpu']:.2f} | {t['total']:.2f} | {load:.1f} |")
    for size in dict.fromkeys(r[0] for r in rows):
        sel = [r[4] for r in rows if r[0] == size]
        lines.append("")
        lines.append(f"{size}: median page → picture {statistics.median(t['page_to_picture'] for t in sel):.2f} s, "
                     f"median total {statistics.median(t['total'] for t in sel):.2f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
