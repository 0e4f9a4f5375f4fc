"""The kill paths of ``singval batch --executor dask`` (a LocalCluster started by the batch): ``kill -9`` of the
batch, Ctrl-C (SIGINT to its process group) and ``kill PID`` (SIGTERM) each leave no process of the batch's
group (nannies, workers, the runs' own processes) after a bounded time, no half-written row or staging folder,
and the same command then completes. As in ``test_batch_runs.py``: the batch is a separate process started with
default signal dispositions, and every wait is on an event (a row, a pid file, the process group)."""

from __future__ import annotations

import json
import os
import signal

import pytest

from .conftest import BAR, TINY, cli, cli_process, fault_env, group_gone, group_pids, rows, wait_for
from .test_batch_runs import STOP_BOUND, _n_rows, _staging

DASK = ["--executor", "dask"]


@pytest.fixture(autouse=True)
def _needs_dask(dask_available):
    if not dask_available:
        pytest.skip("dask.distributed not installed (pip install 'singval[dask]')")


def test_dask_kill_9_mid_batch_leaves_no_half_row_and_rerun_completes(tmp_path, monkeypatch):
    mark = tmp_path / "hanging.pid"
    env = fault_env(monkeypatch, "sleep", "3", mark)  # the k=3 run hangs inside the app until killed
    db, out = tmp_path / "r.sqlite", tmp_path / "runs"
    args = ["batch", BAR, "--solvers", "SCS", "--sweep", "constraints.0.k=2,3", *TINY, "--out", out, "--db", db,
            "--workers", "2", *DASK]
    proc = cli_process(*args, env=env)
    wait_for("the k=2 row and the k=3 run mid-run", lambda: _n_rows(db) and mark.exists(), proc)
    hanging = int(mark.read_text())
    group = group_pids(proc.pid)
    # the batch, its Dask worker processes and the hanging run's process are all in the batch's group
    assert hanging in group and len(group) >= 4, group
    assert _staging(out), "the hanging run is mid-run: its staging folder exists"
    os.kill(proc.pid, signal.SIGKILL)  # the batch process only (the scheduler lived in it)
    proc.wait()
    wait_for("the workers and run processes of the killed batch to end", lambda: group_gone(proc.pid),
             timeout=STOP_BOUND)
    before = rows(db)
    assert [r["status"] for r in before] == ["certified"]
    assert json.loads(before[0]["sweep"]) == {"constraints.0.k": 2}
    assert not _staging(out)  # the interrupted run removed its staging
    monkeypatch.delenv("SINGVAL_BATCH_CHILD")
    r = cli(*args)
    assert r.exit_code == 0, r.output
    after = rows(db)
    assert len(after) == 2 and len({x["run_key"] for x in after}) == 2
    assert next(x for x in after if x["run_key"] == before[0]["run_key"]) == before[0]  # untouched
    assert "1 skipped" in r.output and "1 run (1 certified)" in r.output


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_dask_ctrl_c_and_sigterm_record_nothing_and_clean_up(tmp_path, monkeypatch, how):
    mark = tmp_path / "hanging.pid"
    env = fault_env(monkeypatch, "sleep", "2", mark)
    db, out = tmp_path / "r.sqlite", tmp_path / "runs"
    args = ["batch", BAR, "--solvers", "SCS", "--sweep", "constraints.0.k=2", *TINY, "--out", out, "--db", db,
            "--workers", "1", *DASK]
    proc = cli_process(*args, env=env)
    wait_for("the run to be mid-run", mark.exists, proc)
    assert int(mark.read_text()) in group_pids(proc.pid) and _staging(out)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal does: the batch, the nanny, the worker, the run
    else:
        os.kill(proc.pid, signal.SIGTERM)  # the batch only
    output = proc.communicate(timeout=STOP_BOUND)[0].decode()
    assert proc.returncode == 130, output
    assert "interrupted" in output and "Traceback" not in output
    wait_for("the worker and run processes to end", lambda: group_gone(proc.pid), timeout=STOP_BOUND)
    assert rows(db) == [] and not _staging(out)
    monkeypatch.delenv("SINGVAL_BATCH_CHILD")
    r = cli(*args)
    assert r.exit_code == 0 and "1 run (1 certified)" in r.output, r.output
    assert [x["status"] for x in rows(db)] == ["certified"]
