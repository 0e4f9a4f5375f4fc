"""The SQLite store: WAL, versioned schema, one transaction per row, clear errors."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from singval.runs.batch.store import SCHEMA_VERSION, ResultStore, StoreError

from .conftest import exclusive_lock


def _row(key="k1", status="certified", **kw):
    return {"run_key": key, "problem_key": "p", "config_hash": "c", "status": status, "config_json": {"a": 1}, **kw}


def test_schema_wal_and_rows(tmp_path):
    db = tmp_path / "r.sqlite"
    with ResultStore(db) as st:
        assert st.meta()["schema_version"] == str(SCHEMA_VERSION)
        st.put(_row(objective=1.5, sweep={"constraints.0.k": 2}))
        st.put(_row(objective=1.25))  # the same run again replaces its row
        st.put(_row("k2", status="crashed", objective=float("nan")))
        assert st.count() == 2
        assert st.get("k1")["objective"] == 1.25 and st.get("k1")["config_json"] == {"a": 1}
        assert st.get("k2")["objective"] is None
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()
    with pytest.raises(ValueError, match="unknown columns"):
        ResultStore(db).put({**_row(), "colour": "red"})


def _in_thread(fn, bound: float):
    """Run ``fn`` in a thread; its exception (or None), failing if it has not returned within ``bound`` s."""
    box: list = []

    def target():
        try:
            fn()
            box.append(None)
        except BaseException as exc:  # handed to the test
            box.append(exc)

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(bound)
    assert not t.is_alive(), f"still waiting after {bound:g} s: the wait is not bounded"
    return box[0]


def test_locked_database_fails_fast(tmp_path):
    db = tmp_path / "r.sqlite"
    ResultStore(db).close()
    with ResultStore(db, timeout=0.3) as st:  # the option is what SQLite waits for a lock
        assert st.conn.execute("PRAGMA busy_timeout").fetchone()[0] == 300
    with exclusive_lock(db):
        # a bound derived from the option, generous for a loaded machine: it fails only if the wait never ends
        exc = _in_thread(lambda: ResultStore(db, timeout=0.3), bound=0.3 * 1000)
        assert isinstance(exc, StoreError) and "locked by another process (waited 0.3 s)" in str(exc), exc


def test_unreadable_databases(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(StoreError, match="not a singval results database"):
        ResultStore(junk)
    with pytest.raises(StoreError, match="is a folder"):
        ResultStore(tmp_path)
    with pytest.raises(StoreError, match="no such results database"):
        ResultStore(tmp_path / "missing.sqlite", readonly=True)
    other = tmp_path / "other.sqlite"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match="not a singval results database"):
        ResultStore(other, readonly=True)
    newer = tmp_path / "newer.sqlite"
    ResultStore(newer).close()
    con = sqlite3.connect(newer)
    con.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match="newer singval"):
        ResultStore(newer)


_OPEN_CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.SIG_DFL)
from singval.runs.batch.store import ResultStore, StoreError
sys.stdout.write("ready\\n"); sys.stdout.flush()
sys.stdin.read()  # released when the parent closes every pipe
try:
    ResultStore(sys.argv[1]).close()
    print("opened")
except StoreError as exc:
    print("error:", exc)
"""


def test_new_store_opened_by_several_processes_at_once(tmp_path):
    """Batches started together on a new --db all open it: switching a new file to WAL answers
    "locked" at once, without SQLite's busy wait, to all but one of them (3 processes: 10 of 40 rounds
    failed before the retry); the store retries it."""
    import subprocess
    import sys

    for r in range(8):
        db = tmp_path / f"r{r}.sqlite"
        kids = [subprocess.Popen([sys.executable, "-c", _OPEN_CHILD, str(db)], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, text=True) for _ in range(4)]
        for k in kids:  # all imported and waiting: the opens start together
            assert k.stdout.readline().strip() == "ready"
        for k in kids:
            k.stdin.close()
        outs = [k.stdout.read().strip() for k in kids]
        assert [k.wait(timeout=120) for k in kids] == [0] * 4
        assert outs == ["opened"] * 4, (r, outs)
        con = sqlite3.connect(db)
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        con.close()
