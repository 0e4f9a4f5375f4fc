"""Claims: which batch runs which run now, so that batches sharing one results store never run the same
run twice at once (see the ``claims`` table of :mod:`singval.runs.batch.store`).

A batch claims the runs it is about to start in one ``BEGIN IMMEDIATE`` transaction that also reads
their rows, so of two batches started at once on overlapping plans each run goes to exactly one of
them; the other waits for it (:func:`holders`) and then finds its row. A claim of a process that is
gone (a batch killed with ``kill -9``) is taken over.
"""

from __future__ import annotations

import contextlib
import os
import socket
import sqlite3
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from singval.runs.batch.store import ResultStore, _now, decode

__all__ = ["claim", "claim_alive", "holders"]


def _proc_stat(pid: int) -> tuple[str, str] | None:
    """State letter and start time (clock ticks since boot) of process ``pid`` from /proc, or None."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return fields[0], fields[19]
    except (OSError, IndexError):
        return None


def _pid_start(pid: int) -> str | None:
    """Start time of process ``pid``, to tell a reused pid apart."""
    st = _proc_stat(pid)
    return st[1] if st else None


def claim_alive(claim: Mapping[str, Any]) -> bool:
    """Whether the batch that holds ``claim`` (a ``claims`` row) still runs.

    On this host: its pid exists and started when the claim says. Claims of other hosts are taken as
    alive (their processes cannot be checked from here).
    """
    if claim.get("host") != socket.gethostname():
        return True
    pid = int(claim.get("pid") or 0)
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    st = _proc_stat(pid)
    if st is None:  # no /proc: the pid exists
        return True
    state, start = st
    return state not in ("Z", "X") and not (claim.get("pid_start") and start != claim["pid_start"])


def claim(store: ResultStore, keys: Iterable[str], batch_id: str, wanted: Callable[[str, dict | None], bool]
          ) -> tuple[list[str], list[str]]:
    """Claim the runs of ``keys`` that ``wanted(key, row)`` says to run, in one transaction.

    Parameters
    ----------
    keys : str
        Run keys.
    batch_id : str
        The claiming batch.
    wanted : callable
        ``(run key, its current row or None) -> bool``; decided inside the transaction, so a row
        another batch has just written is seen.

    Returns
    -------
    claimed, busy : list of str
        Keys now claimed by ``batch_id``, and keys claimed by another live batch (left to it).
        The others need no run.
    """
    conn = store.conn
    me = (batch_id, socket.gethostname(), os.getpid(), _pid_start(os.getpid()), _now())
    claimed: list[str] = []
    busy: list[str] = []
    try:
        conn.execute("BEGIN IMMEDIATE")
        for key in keys:
            held = conn.execute("SELECT * FROM claims WHERE run_key = ?", (key,)).fetchone()
            if held is not None and held["batch_id"] != batch_id and claim_alive(dict(held)):
                busy.append(key)
                continue
            rows = conn.execute("SELECT * FROM runs WHERE run_key = ?", (key,)).fetchall()
            if not wanted(key, decode(rows[0]) if rows else None):
                continue
            conn.execute("INSERT OR REPLACE INTO claims VALUES (?, ?, ?, ?, ?, ?)", (key, *me))
            claimed.append(key)
        conn.execute("COMMIT")
    except BaseException as exc:
        if conn.in_transaction:
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
        if isinstance(exc, sqlite3.Error):
            raise store._explain(exc) from None
        raise
    return claimed, busy

def holders(store: ResultStore, keys: Iterable[str], batch_id: str) -> list[dict]:
    """The live claims of other batches on ``keys`` (``claims`` rows)."""
    keys = list(keys)
    if not keys:
        return []
    found = store._read(f"SELECT * FROM claims WHERE run_key IN ({', '.join('?' * len(keys))})", keys)
    return [c for c in found if c["batch_id"] != batch_id and claim_alive(c)]

