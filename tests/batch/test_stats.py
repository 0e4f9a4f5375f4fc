"""Benchmark statistics: shifted geometric mean, objective gaps, performance profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from singval.runs.batch.stats import (
    latest_rows,
    objective_gaps,
    performance_profile,
    shifted_geometric_mean,
    table_by_problem,
)


def test_shifted_geometric_mean():
    assert shifted_geometric_mean([1.0, 100.0], shift=10.0) == pytest.approx(math.sqrt(11 * 110) - 10)
    assert shifted_geometric_mean([5.0, 5.0, 5.0]) == pytest.approx(5.0)
    assert shifted_geometric_mean([2.0, 8.0], shift=0.0) == pytest.approx(4.0)
    assert math.isnan(shifted_geometric_mean([]))


def _row(p, s, status="certified", obj=1.0, t=1.0, fin="2026"):
    return {"problem_key": p, "solver": s, "solver_requested": s, "preset": "default", "status": status,
            "objective": obj, "total_time": t, "finished": fin}


def test_gaps_and_profile():
    rows = [_row("a", "X", obj=1.0, t=1.0), _row("a", "Y", obj=1.1, t=4.0),
            _row("b", "X", status="infeasible", obj=None, t=2.0), _row("b", "Y", obj=3.0, t=2.0)]
    byp = table_by_problem(rows, with_preset=False)
    gaps = objective_gaps(byp)
    assert gaps["a"]["X"] == 0 and gaps["a"]["Y"] == pytest.approx(0.1) and gaps["b"]["X"] is None
    ratios, tau_max = performance_profile(byp, ["X", "Y"])
    assert np.allclose(ratios["X"], [1.0, np.inf]) and np.allclose(ratios["Y"], [4.0, 1.0]) and tau_max == 4.0


def test_latest_rows_keeps_newest():
    rows = [_row("a", "X", obj=2.0, fin="2026-01"), _row("a", "X", obj=1.0, fin="2026-02")]
    assert [r["objective"] for r in latest_rows(rows)] == [1.0]
