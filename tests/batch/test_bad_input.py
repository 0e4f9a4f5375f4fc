"""Bad input to batch / compare / report: one clear line, exit 2, nothing run, no hang."""

from __future__ import annotations

import socket
import sys
import threading

import pytest

from .conftest import BAR, ROOT, TINY, cli, exclusive_lock


def _one_error_line(r) -> str:
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2, r.output
    assert len(lines) == 1 and lines[0].startswith("error:"), r.output
    assert "Traceback" not in r.output
    return lines[0]


def test_unknown_solver_lists_the_installed_ones(tmp_path):
    line = _one_error_line(cli("batch", BAR, "--solvers", "SCS,NOPE", "--out", tmp_path / "o"))
    assert "'NOPE'" in line and "SCS" in line and "CLARABEL" in line
    assert not (tmp_path / "o").exists()
    line = _one_error_line(cli("compare", BAR, "--solvers", "GUROBI_SDP", "--out", tmp_path / "o"))
    assert "GUROBI_SDP" in line and "usable here" in line


def test_missing_sweep_key_names_key_and_config(tmp_path):
    arap = ROOT / "configs" / "bar_arap.yaml"
    line = _one_error_line(cli("batch", BAR, arap, "--sweep", "constraints.0.k=2,3", "--out", tmp_path / "o"))
    assert "--sweep constraints.0.k" in line and str(arap) in line
    line = _one_error_line(cli("batch", BAR, "--sweep", "mesh.colour=1,2", "--out", tmp_path / "o"))
    assert "mesh.colour" in line and str(BAR) in line
    line = _one_error_line(cli("batch", BAR, "--sweep", "constraints.0.k", "--out", tmp_path / "o"))
    assert "expected key=v1,v2" in line


def test_locked_database(tmp_path):
    db = tmp_path / "r.sqlite"
    assert cli("batch", BAR, *TINY, "--db", db, "--dry-run").exit_code == 0  # creates the store
    with exclusive_lock(db):
        line = _one_error_line(cli("batch", BAR, *TINY, "--db", db, "--db-timeout", "0.5", "--out", tmp_path / "o"))
        assert "locked by another process (waited 0.5 s)" in line and str(db) in line


def test_unreadable_database(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"\x00garbage" * 512)
    line = _one_error_line(cli("batch", BAR, *TINY, "--db", junk, "--out", tmp_path / "o"))
    assert "not a singval results database" in line
    line = _one_error_line(cli("report", "--db", junk, "--out", tmp_path / "rep"))
    assert "not a singval results database" in line
    line = _one_error_line(cli("report", "--db", tmp_path / "none.sqlite"))
    assert "no such results database" in line


def test_scheduler_that_does_not_answer(tmp_path, dask_available):
    if not dask_available:
        pytest.skip("dask.distributed not installed")
    # a socket that accepts connections and never says anything
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    port = srv.getsockname()[1]
    try:
        line = _one_error_line(cli("batch", BAR, *TINY, "--out", tmp_path / "o", "--scheduler",
                                   f"tcp://127.0.0.1:{port}", "--connect-timeout", "1.5"))
        assert f"tcp://127.0.0.1:{port}" in line and "no answer from the Dask scheduler within 1.5 s" in line
        # the probe alone, in a thread: it must give up; the bound (the probe's own limit, timeout + 5 s, times
        # a wide margin for a loaded machine) only fails if it waits forever, as distributed.Client would
        from singval.runs.batch.executors import ExecutorError, _probe_scheduler

        timeout = 0.2
        box: list = []
        t = threading.Thread(target=lambda: box.append(_catch(lambda: _probe_scheduler(
            f"tcp://127.0.0.1:{port}", timeout))), daemon=True)
        t.start()
        t.join(50 * (timeout + 5.0))
        assert not t.is_alive(), "the scheduler probe did not give up"
        assert isinstance(box[0], ExecutorError) and "within 0.2 s" in str(box[0])
    finally:
        srv.close()
    assert not list((tmp_path / "o").glob("bar_*"))


def _catch(fn):
    try:
        fn()
    except Exception as exc:
        return exc
    return None


def test_dask_missing_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    line = _one_error_line(cli("batch", BAR, *TINY, "--executor", "dask", "--out", tmp_path / "o"))
    assert "pip install 'singval[dask]'" in line


def test_bad_executor_and_override(tmp_path):
    assert "unknown --executor" in _one_error_line(cli("batch", BAR, *TINY, "--executor", "slurm",
                                                       "--out", tmp_path / "o"))
    line = _one_error_line(cli("batch", BAR, "--set", "loop.max_iters=0", "--out", tmp_path / "o"))
    assert "--set loop.max_iters=0" in line
