"""The report from synthetic rows (no runs): presets as solver settings, failures, statistics, both formats."""

from __future__ import annotations

import math

from matplotlib import image as mpimg

from singval.runs.batch.report import write_report


def _row(p, solver, preset, status="certified", obj=1.0, t=1.0, n=100, err=None):
    return {"run_key": f"{p}{solver}{preset}", "problem_key": p, "name": f"bar_{p}", "sweep": {"constraints.0.k": 2},
            "solver": solver, "solver_requested": solver, "solver_version": "1.0", "preset": preset,
            "status": status, "objective": obj, "total_time": t, "n_elements": n, "max_distortion": 1.9,
            "distortion_bound": 2.0, "distortion_percentiles": [1.0 + i / 100 for i in range(101)],
            "finished": "2026", "error": err, "output_path": None, "render_path": None}


def test_report_with_presets_and_failures(tmp_path):
    rows = [_row("a", "SCS", "low", t=1.0, obj=1.001), _row("a", "SCS", "high", t=4.0, obj=1.0),
            _row("a", "CLARABEL", "low", t=2.0, obj=1.0),
            _row("b", "SCS", "low", t=10.0, n=1000), _row("b", "SCS", "high", status="crashed", obj=None, t=None,
                                                          err="crashed: killed by SIGSEGV"),
            _row("b", "CLARABEL", "low", t=30.0, n=1000)]
    out = write_report(rows, tmp_path / "rep", shift=10.0)
    num = out["numbers"]
    assert num["with_preset"] and num["solver_labels"] == ["CLARABEL/low", "SCS/high", "SCS/low"]
    assert num["common_problems"] == 1  # only problem a was solved by every setting
    s = num["solvers"]
    assert s["SCS/high"]["success"] == 0.5 and s["SCS/high"]["statuses"] == {"certified": 1, "crashed": 1}
    assert math.isclose(s["SCS/low"]["sgm_time"], 1.0) and math.isclose(s["SCS/low"]["max_gap"], 1e-3)
    md = out["markdown"].read_text()
    assert "| SCS/high |" in md and "killed by SIGSEGV" in md and "## Failures" in md
    html = out["html"].read_text()
    assert html.startswith("<!DOCTYPE html>") and "<em>solved</em>" in html and "<code>certified</code>" in html
    for p in out["plots"]:
        assert mpimg.imread(p).shape[1] > 500
