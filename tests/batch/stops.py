"""The stop scenarios of a batch, shared by the local executor's tests (``test_batch_runs.py``) and Dask's
(``test_dask_signals.py``): a batch whose k=3 (or k=2) run hangs inside the app is killed with ``kill -9``, or
stopped with Ctrl-C / SIGTERM; then nothing half-written is left, and the same command completes.

The batch is a separate process started with default signal dispositions (``conftest.cli_process``), and every
wait is on an event (a row, the hanging run's pid file, the process group), bounded by :data:`STOP_BOUND`."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
from collections.abc import Callable
from pathlib import Path

from singval.runs.batch.child import ORPHAN_GRACE

from .conftest import BAR, EVENT_WAIT, TINY, cli, cli_process, fault_env, group_gone, rows, wait_for

#: Bound (s) for the run processes of a stopped batch to be gone: the child's own grace before it exits hard,
#: the executor's SIGKILL grace, and a wide margin for a loaded machine (a bound of the behaviour, not a speed).
STOP_BOUND = 4 * (ORPHAN_GRACE + 5.0) + EVENT_WAIT / 4

#: What an executor's test checks while the hanging run is mid-run: ``(batch process, the run's pid)``.
MidRun = Callable[[subprocess.Popen, int], None]


def n_rows(db: Path) -> int:
    """Rows in the batch's results database so far (0 before it has created its tables)."""
    try:
        return len(rows(db)) if db.exists() else 0
    except sqlite3.OperationalError:  # the batch is still creating its tables
        return 0


def staging(out: Path) -> list[Path]:
    """The staging folders (``*.partial-*``) of runs in flight under ``out``."""
    return [p for p in out.iterdir() if ".partial-" in p.name] if out.exists() else []


def _rerun(args: list, monkeypatch):
    monkeypatch.delenv("SINGVAL_BATCH_CHILD")  # the same command, without the hanging fault
    r = cli(*args)
    assert r.exit_code == 0, r.output
    return r


def kill_9_mid_batch(tmp_path: Path, monkeypatch, extra: list[str], mid_run: MidRun | None = None) -> None:
    """``kill -9`` of the batch (only) while its k=3 run hangs after the k=2 row: the run processes end within
    :data:`STOP_BOUND`, the k=2 row stays as it was and no staging is left; the rerun skips k=2 and runs k=3."""
    mark = tmp_path / "hanging.pid"
    env = fault_env(monkeypatch, "sleep", "3", mark)  # the k=3 run hangs inside the app until killed
    db, out = tmp_path / "r.sqlite", tmp_path / "runs"
    args = ["batch", BAR, "--solvers", "SCS", "--sweep", "constraints.0.k=2,3", *TINY, "--out", out, "--db", db,
            "--workers", "2", *extra]
    proc = cli_process(*args, env=env)
    wait_for("the k=2 row and the k=3 run mid-run", lambda: n_rows(db) and mark.exists(), proc)
    if mid_run is not None:
        mid_run(proc, int(mark.read_text()))
    assert staging(out), "the hanging run is mid-run: its staging folder exists"
    os.kill(proc.pid, signal.SIGKILL)  # the batch process only; its run processes notice and stop
    proc.wait()
    wait_for("the run processes of the killed batch to end", lambda: group_gone(proc.pid), timeout=STOP_BOUND)
    before = rows(db)
    assert [r["status"] for r in before] == ["certified"]
    assert json.loads(before[0]["sweep"]) == {"constraints.0.k": 2}
    assert not staging(out)  # the interrupted run removed its staging
    r = _rerun(args, monkeypatch)
    after = rows(db)
    assert len(after) == 2 and len({x["run_key"] for x in after}) == 2
    assert next(x for x in after if x["run_key"] == before[0]["run_key"]) == before[0]  # untouched
    assert "1 skipped" in r.output and "1 run (1 certified)" in r.output


def interrupt_mid_run(tmp_path: Path, monkeypatch, how: str, extra: list[str],
                      mid_run: MidRun | None = None) -> None:
    """Ctrl-C (``how="ctrl-c"``: SIGINT to the whole process group, as a terminal does) or ``kill PID``
    (``"sigterm"``: the batch only) while the only run hangs: exit 130 without a traceback, no row, no staging
    folder, no process left; the same command then completes."""
    mark = tmp_path / "hanging.pid"
    env = fault_env(monkeypatch, "sleep", "2", mark)
    db, out = tmp_path / "r.sqlite", tmp_path / "runs"
    args = ["batch", BAR, "--solvers", "SCS", "--sweep", "constraints.0.k=2", *TINY, "--out", out, "--db", db,
            *extra]
    proc = cli_process(*args, env=env)
    wait_for("the run to be mid-run", mark.exists, proc)
    if mid_run is not None:
        mid_run(proc, int(mark.read_text()))
    assert staging(out)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)
    else:
        os.kill(proc.pid, signal.SIGTERM)
    output = proc.communicate(timeout=STOP_BOUND)[0].decode()
    assert proc.returncode == 130, output
    assert "interrupted" in output and "Traceback" not in output
    wait_for("the run processes to end", lambda: group_gone(proc.pid), timeout=STOP_BOUND)
    assert rows(db) == [] and not staging(out)
    r = _rerun(args, monkeypatch)
    assert "1 run (1 certified)" in r.output, r.output
    assert [x["status"] for x in rows(db)] == ["certified"]
