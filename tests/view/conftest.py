"""Fixtures of the viewer tests: one tiny `singval batch` (two bar runs, k = 2 and 3) whose results database
and run folders every test reads."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from singval.cli import app

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))  # for the shared testkit
from testkit import db_rows  # noqa: E402,F401  (the view tests import it from here)

BAR = ROOT / "configs" / "bar_arap_bcd.yaml"
SMALL = ["--set", "mesh.counts=[8,3,3]", "--set", "loop.max_iters=4"]


@pytest.fixture(scope="session")
def bar_batch(tmp_path_factory) -> Path:
    """Output folder of ``singval batch bar_arap_bcd.yaml --sweep constraints.0.k=2,3`` (168-tet bars)."""
    out = tmp_path_factory.mktemp("view") / "runs"
    r = CliRunner().invoke(app, ["batch", str(BAR), "--sweep", "constraints.0.k=2,3", *SMALL, "--out", str(out),
                                 "--workers", "2", "--quiet"])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="session")
def bar_run(bar_batch) -> Path:
    """The k = 2 run folder of the batch."""
    row = next(r for r in db_rows(bar_batch / "results.sqlite") if '"constraints.0.k": 2' in r["sweep"])
    return Path(row["output_path"])


@pytest.fixture(scope="session")
def big_run(tmp_path_factory) -> Path:
    """A 45,000-tet run folder (generated map, no solve)."""
    from .bigrun import make_big_run

    return make_big_run(tmp_path_factory.mktemp("big") / "bar45k")
