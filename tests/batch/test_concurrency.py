"""Two batches on one results store and output folder at once: every run is run by exactly one of them
(a claim per run key in the store), the other waits for it; a claim of a dead batch is taken over."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

from singval.runs.batch import claims
from singval.runs.batch.store import ResultStore

from .conftest import BAR, EVENT_WAIT, TINY, cli_process, rows


def _row(key: str) -> dict:
    return {"run_key": key, "problem_key": "p", "config_hash": "c", "status": "certified", "config_json": {}}


def test_two_batches_at_once_on_overlapping_plans(tmp_path):
    db, out = tmp_path / "r.sqlite", tmp_path / "runs"
    common = ["--solvers", "SCS", *TINY, "--out", out, "--db", db, "--workers", "1"]
    a = cli_process("batch", BAR, "--sweep", "constraints.0.k=2,3,4", *common)
    b = cli_process("batch", BAR, "--sweep", "constraints.0.k=4,3,5", *common)
    outs = [p.communicate(timeout=EVENT_WAIT)[0].decode() for p in (a, b)]
    for p, o in zip((a, b), outs, strict=True):
        assert p.returncode == 0, o
        assert "locked" not in o and "Traceback" not in o, o
    rs = rows(db)
    ks = sorted(json.loads(r["sweep"])["constraints.0.k"] for r in rs)
    assert ks == [2, 3, 4, 5]  # one row per run: k = 3 and 4 were planned by both
    assert all(r["status"] == "certified" for r in rs)
    folders = sorted(p.name for p in out.iterdir() if not p.name.startswith(("_", ".")) and p.is_dir())
    assert folders == sorted(Path(r["output_path"]).name for r in rs)  # one folder each, none "-<timestamp>"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no staging, no backup
    con_batches = ResultStore(db, readonly=True).batches()
    assert len(con_batches) == 2 and sum(x["ran"] for x in con_batches) == 4
    assert sum(x["skipped"] for x in con_batches) == 2  # the two shared runs: done by the other batch
    assert all(x["status"] == "done" for x in con_batches)
    with ResultStore(db) as st:
        assert st.conn.execute("SELECT COUNT(*) FROM claims").fetchone()[0] == 0  # all released


def test_claims_busy_taken_over_and_released(tmp_path):
    db = tmp_path / "r.sqlite"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    with ResultStore(db) as st:
        want = lambda key, row: row is None  # noqa: E731 - run what has no row
        # a live batch (this process, another batch id) holds k1; a dead one held k2
        assert claims.claim(st, ["k1"], "live", want) == (["k1"], [])
        st.conn.execute("INSERT INTO claims VALUES ('k2', 'dead', ?, ?, NULL, 'then')",
                        (socket.gethostname(), dead.pid))
        st.put(_row("k3"))
        mine, busy = claims.claim(st, ["k1", "k2", "k3", "k4"], "me", want)
        assert (mine, busy) == (["k2", "k4"], ["k1"])  # k2 taken over, k3 has its row, k1 left to its batch
        assert [h["batch_id"] for h in claims.holders(st, ["k1", "k2", "k4"], "me")] == ["live"]
        st.put(_row("k2"), release="me")  # the row and the release in one transaction
        assert {r[0] for r in st.conn.execute("SELECT run_key FROM claims")} == {"k1", "k4"}
        st.release("me")
        assert {r[0] for r in st.conn.execute("SELECT run_key FROM claims")} == {"k1"}
        # a reused pid (same number, other start time) is not the claimant
        st.conn.execute("UPDATE claims SET pid_start = '1' WHERE run_key = 'k1'")
        assert claims.claim(st, ["k1"], "me", want) == (["k1"], [])
