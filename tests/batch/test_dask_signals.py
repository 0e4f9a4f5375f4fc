"""The kill paths of ``singval batch --executor dask`` (a LocalCluster started by the batch): ``kill -9`` of the
batch, Ctrl-C (SIGINT to its process group) and ``kill PID`` (SIGTERM) each leave no process of the batch's
group (nannies, workers, the runs' own processes) after a bounded time, no half-written row or staging folder,
and the same command then completes. The scenarios are the local executor's (``stops.py``): the batch is a
separate process started with default signal dispositions, and every wait is on an event (a row, a pid file,
the process group)."""

from __future__ import annotations

import pytest

from .conftest import group_pids
from .stops import interrupt_mid_run, kill_9_mid_batch

DASK = ["--executor", "dask"]


@pytest.fixture(autouse=True)
def _needs_dask(dask_available):
    if not dask_available:
        pytest.skip("dask.distributed not installed (pip install 'singval[dask]')")


def _dask_kill_9_mid_run(proc, hanging: int) -> None:
    group = group_pids(proc.pid)
    # the batch, its Dask worker processes and the hanging run's process are all in the batch's group
    assert hanging in group and len(group) >= 4, group


def test_dask_kill_9_mid_batch_leaves_no_half_row_and_rerun_completes(tmp_path, monkeypatch):
    """``kill -9`` of the batch process only (the scheduler lived in it): workers and runs end too."""
    kill_9_mid_batch(tmp_path, monkeypatch, DASK, _dask_kill_9_mid_run)


def _dask_run_in_group(proc, hanging: int) -> None:
    assert hanging in group_pids(proc.pid)  # Ctrl-C reaches the batch, the nanny, the worker and the run


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_dask_ctrl_c_and_sigterm_record_nothing_and_clean_up(tmp_path, monkeypatch, how):
    interrupt_mid_run(tmp_path, monkeypatch, how, ["--workers", "1", *DASK], _dask_run_in_group)
