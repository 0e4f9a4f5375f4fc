"""Helpers of the batch tests: the tiniest bar (5 x 2 x 2 vertices, 24 tets, 3 solves per run)."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from singval.cli import app

ROOT = Path(__file__).resolve().parents[2]
BAR = ROOT / "configs" / "bar_arap_bcd.yaml"
SQUARE = ROOT / "configs" / "square_eqc_2d.yaml"
TINY = ["--set", "mesh.counts=[5,2,2]", "--set", "loop.max_iters=3"]
FAULT_CHILD = Path(__file__).with_name("fault_child.py")


def cli(*args: str):
    """Invoke the singval CLI in-process; returns click's Result (output = stdout + stderr)."""
    return CliRunner().invoke(app, [str(a) for a in args])


def cli_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *[p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]])
    return env


def cli_process(*args: str, **kw) -> subprocess.Popen:
    """The singval CLI as a separate process (its own session, so its whole process group can be checked)."""
    return subprocess.Popen([sys.executable, "-m", "singval.cli", *map(str, args)], cwd=kw.pop("cwd", ROOT),
                            env=kw.pop("env", cli_env()), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True, **kw)


def rows(db: Path) -> list[dict]:
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in con.execute("SELECT * FROM runs ORDER BY run_key")]
    finally:
        con.close()


def fault_env(monkeypatch, mode: str, when: str) -> None:
    """Make runs whose constraints.0.k equals ``when`` misbehave (``segv``: crash; ``sleep``: hang)."""
    monkeypatch.setenv("SINGVAL_BATCH_CHILD", f"{sys.executable} {FAULT_CHILD}")
    monkeypatch.setenv("SINGVAL_FAULT_MODE", mode)
    monkeypatch.setenv("SINGVAL_FAULT_WHEN", when)


@pytest.fixture(scope="session")
def dask_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True
