"""Smoke run of benchmarks/paper_scale.py --quick (quarter-size problems, no timing claims): the benchmark
runs end to end and every row it writes is certified by its own SVD check."""

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_paper_scale_quick_smoke(tmp_path):
    out = tmp_path / "ps"
    cmd = [sys.executable, str(ROOT / "benchmarks" / "paper_scale.py"), "--quick", "--problems", "icp,karcher",
           "--runs", "icp:SINGVAL_ADMM,karcher:CLARABEL,karcher:SINGVAL_ADMM", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    with open(out.with_suffix(".csv")) as fh:
        rows = {(r["problem"], r["solver"]): r for r in csv.DictReader(fh)}
    assert rows[("icp", "SINGVAL_ADMM")]["status"] == "certified"
    assert rows[("karcher", "CLARABEL")]["status"] == "certified"
    assert rows[("karcher", "SINGVAL_ADMM")]["status"].startswith("n/a")  # outside the ADMM's structure
    assert float(rows[("icp", "SINGVAL_ADMM")]["wall"]) > 0
    md = out.with_suffix(".md").read_text()
    assert "quick: quarter size, no timing claims" in md
