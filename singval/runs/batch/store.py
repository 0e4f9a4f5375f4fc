"""The results store: one SQLite file (standard library ``sqlite3``, WAL mode), one row per finished run.

A row is written in a single transaction when its run has finished (whatever the outcome), so a
batch killed at any moment leaves only whole rows; runs without a row are simply run again next
time. The schema is versioned (table ``meta``, key ``schema_version``).

Tables
------
``runs``
    One row per run, keyed by the run's identity key (see :mod:`singval.runs.batch.plan`).
``batches``
    One row per batch invocation (``status`` ``running`` until it ends: ``done`` / ``interrupted``;
    a batch that was killed stays ``running``).
``claims``
    The runs a batch is running now (run key -> batch, host, pid and the pid's start time). Two
    batches on one store never run the same run at once: a run claimed by a live batch is left to it
    (and waited for); a claim whose process is gone (killed batch) is taken over. A claim is released
    in the transaction that writes its run's row, and when its batch ends.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import sqlite3
import time
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from singval.errors import SingvalError

__all__ = ["COLUMNS", "FAILED", "SCHEMA_VERSION", "ResultStore", "StoreError"]

SCHEMA_VERSION = 1

#: Statuses of runs that did not produce a result (``--retry-failed`` runs them again).
FAILED = ("crashed", "error", "timeout")

#: Column name -> SQL type of the ``runs`` table, in order.
COLUMNS: dict[str, str] = {
    "run_key": "TEXT PRIMARY KEY",
    "problem_key": "TEXT NOT NULL",
    "config_hash": "TEXT NOT NULL",
    "batch_id": "TEXT",
    "name": "TEXT",
    "app": "TEXT",
    "config_file": "TEXT",
    "sweep": "TEXT",             # JSON: sweep key -> value
    "overrides": "TEXT",         # JSON list of the --set texts applied
    "solver_requested": "TEXT",  # as planned (or 'auto')
    "solver": "TEXT",            # the solver that ran
    "solver_version": "TEXT",
    "preset": "TEXT",
    "settings": "TEXT",          # JSON: the solver options of the preset + config solver.options
    "status": "TEXT NOT NULL",
    "exit_code": "INTEGER",
    "message": "TEXT",
    "objective": "REAL",
    "iterations": "INTEGER",     # main re-anchoring iterations
    "solves": "INTEGER",         # convex solves (all phases)
    "solver_iterations": "INTEGER",
    "compile_time": "REAL",
    "solve_time": "REAL",
    "total_time": "REAL",        # wall time of the run (app), as in result.json totals.wall_time
    "process_time": "REAL",      # wall time of the run's process (imports, set-up and outputs included)
    "dim": "INTEGER",
    "n_vertices": "INTEGER",
    "n_elements": "INTEGER",
    "certified": "INTEGER",      # 1 when the independent SVD certificate holds
    "max_distortion": "REAL",
    "max_sigma_max": "REAL",
    "min_sigma_min": "REAL",
    "flips": "INTEGER",
    "worst_violation": "REAL",
    "distortion_bound": "REAL",
    "certificate": "TEXT",       # JSON: the certificate summary of result.json
    "distortion_percentiles": "TEXT",  # JSON: 0..100 percentiles of the per-element distortion
    "output_path": "TEXT",
    "render_path": "TEXT",
    "error": "TEXT",
    "config_json": "TEXT NOT NULL",  # the resolved config
    "singval_version": "TEXT",
    "host": "TEXT",
    "started": "TEXT",
    "finished": "TEXT",
}

_JSON_COLUMNS = ("sweep", "overrides", "settings", "certificate", "distortion_percentiles", "config_json")

_SCHEMA = [
    "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)",
    "CREATE TABLE IF NOT EXISTS runs (" + ", ".join(f"{c} {t}" for c, t in COLUMNS.items()) + ")",
    "CREATE INDEX IF NOT EXISTS runs_problem ON runs (problem_key)",
    "CREATE TABLE IF NOT EXISTS batches (batch_id TEXT PRIMARY KEY, started TEXT, finished TEXT, status TEXT, "
    "argv TEXT, executor TEXT, workers INTEGER, planned INTEGER, skipped INTEGER, ran INTEGER, failed INTEGER, "
    "wall_time REAL, host TEXT)",
    "CREATE TABLE IF NOT EXISTS claims (run_key TEXT PRIMARY KEY, batch_id TEXT NOT NULL, host TEXT, pid INTEGER, "
    "pid_start TEXT, claimed TEXT)",
]


class StoreError(SingvalError):
    """The results database cannot be opened, read or written (locked, not a database, no permission)."""


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class ResultStore:
    """The SQLite results file of a batch.

    Parameters
    ----------
    path : path or ``":memory:"``
    timeout : float
        Seconds to wait for another process's lock before failing with :class:`StoreError`.
    readonly : bool
        Open an existing file for reading only (the report).

    Raises
    ------
    StoreError
        One line saying what is wrong with the file and what to do.
    """

    def __init__(self, path: str | os.PathLike, *, timeout: float = 10.0, readonly: bool = False) -> None:
        self.path = str(path)
        self.timeout = float(timeout)
        self.readonly = readonly
        self._conn: sqlite3.Connection | None = None
        self._open()

    # ------------------------------------------------------------------------------------ opening

    def _explain(self, exc: BaseException) -> StoreError:
        text = str(exc)
        low = text.lower()
        if "locked" in low or "busy" in low:
            why = (f"the database is locked by another process (waited {self.timeout:g} s); wait for the other "
                   "batch to finish, or use another --db")
        elif "disk is full" in low or "no space" in low:
            why = ("cannot be written: the disk is full (earlier rows are kept); free some space and rerun the "
                   "same command")
        elif "not a database" in low or "malformed" in low or "file is encrypted" in low:
            why = "is not a singval results database (not an SQLite file, or damaged); give another --db"
        elif "unable to open" in low or "readonly" in low or "read-only" in low or "permission" in low:
            why = f"cannot be opened for {'reading' if self.readonly else 'writing'} ({text}); check the path and " \
                  "its permissions, or give another --db"
        else:
            why = f"database error: {text}"
        return StoreError(f"{self.path}: {why}")

    def _open(self) -> None:
        self._check_path()
        conn = None
        try:
            conn = self._connect()
            version = self._read_version(conn) if self.readonly else self._create_or_read_schema(conn)
            if version is None:
                raise StoreError(f"{self.path}: is an SQLite file but not a singval results database (no schema "
                                 "version); give another --db")
            self._check_version(version)
        except sqlite3.Error as exc:
            self._close_quietly(conn)
            raise self._explain(exc) from None
        except BaseException:
            self._close_quietly(conn)
            raise
        self._conn = conn

    def _check_path(self) -> None:
        """A clear StoreError for a path that cannot be the database (a folder, missing, unreadable, read-only)."""
        p = Path(self.path)
        if self.path == ":memory:":
            return
        if p.is_dir():
            raise StoreError(f"{self.path}: is a folder; --db needs a file name, e.g. {p / 'results.sqlite'}")
        if self.readonly and not p.is_file():
            raise StoreError(f"{self.path}: no such results database; run `singval batch ... --db {self.path}` "
                             "first")
        if p.exists() and not os.access(p, os.R_OK):
            raise StoreError(f"{self.path}: cannot be read (permission denied); check its permissions")
        if not self.readonly:
            if not p.parent.exists():
                p.parent.mkdir(parents=True, exist_ok=True)
            if p.exists() and not os.access(p, os.W_OK):
                raise StoreError(f"{self.path}: is read-only (permission denied); check its permissions or "
                                 "give another --db")

    def _connect(self) -> sqlite3.Connection:
        """The connection (read-only through a URI), rows by name, the busy timeout set."""
        if self.readonly:
            uri = f"file:{Path(self.path).resolve()}?mode=ro"
            conn = sqlite3.connect(uri, uri=True, timeout=self.timeout, isolation_level=None)
        else:
            conn = sqlite3.connect(self.path, timeout=self.timeout, isolation_level=None)
        conn.row_factory = sqlite3.Row
        conn.execute(f"PRAGMA busy_timeout = {int(self.timeout * 1000)}")
        return conn

    def _read_version(self, conn: sqlite3.Connection) -> int | None:
        """The schema version stored in the file (None when it has none)."""
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone() \
            if "meta" in tables else None
        return self._version(row)

    def _create_or_read_schema(self, conn: sqlite3.Connection) -> int | None:
        """WAL mode, then in one transaction: refuse a foreign or newer file, create what is missing."""
        mode = self._journal_mode_wal(conn)
        if self.path != ":memory:" and str(mode).lower() != "wal":
            raise StoreError(f"{self.path}: cannot switch the database to WAL mode (got {mode!r}); "
                             "put it on a local file system")
        conn.execute("PRAGMA synchronous = NORMAL")
        conn.execute("BEGIN IMMEDIATE")
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables and "meta" not in tables:
                raise StoreError(f"{self.path}: is an SQLite file but not a singval results database "
                                 f"(tables {', '.join(sorted(tables))}); give another --db")
            row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone() \
                if "meta" in tables else None
            version = self._version(row)
            if version is not None and version > SCHEMA_VERSION:
                self._check_version(version)  # before anything is written: a newer file stays as it is
            for stmt in _SCHEMA:
                conn.execute(stmt)
            if row is None:
                conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
                conn.execute("INSERT OR IGNORE INTO meta VALUES ('created', ?)", (_now(),))
                version = SCHEMA_VERSION
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        return version

    def _journal_mode_wal(self, conn: sqlite3.Connection) -> str:
        """Switch to WAL mode, retried until ``timeout``: two processes switching a new file together get
        "database is locked" at once, without SQLite's busy wait (10 of 40 rounds of three failed in 2 ms)."""
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                return str(conn.execute("PRAGMA journal_mode = WAL").fetchone()[0])
            except sqlite3.OperationalError as exc:
                low = str(exc).lower()
                if ("locked" not in low and "busy" not in low) or time.monotonic() >= deadline:
                    raise
                time.sleep(0.005)

    def _version(self, row: Any) -> int | None:
        if row is None:
            return None
        try:
            return int(row[0])
        except (TypeError, ValueError):
            raise StoreError(f"{self.path}: is not a singval results database (schema version {row[0]!r}); give "
                             "another --db") from None

    def _check_version(self, version: int) -> None:
        if version > SCHEMA_VERSION:
            raise StoreError(f"{self.path}: was written by a newer singval (schema {version}, this one reads "
                             f"{SCHEMA_VERSION}); upgrade singval or use another --db (the file is left as it is)")

    @staticmethod
    def _close_quietly(conn: sqlite3.Connection | None) -> None:
        if conn is not None:
            with contextlib.suppress(sqlite3.Error):
                conn.close()

    @property
    def conn(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"{self.path}: the store is closed")
        return self._conn

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------------------------- writes

    def _write(self, sql: str, params: Iterable[Any], *more: tuple[str, Iterable[Any]]) -> None:
        conn = self.conn
        try:
            conn.execute("BEGIN IMMEDIATE")  # one transaction: the row is there whole or not at all
            conn.execute(sql, tuple(params))
            for q, ps in more:
                conn.execute(q, tuple(ps))
            conn.execute("COMMIT")
        except sqlite3.Error as exc:
            if conn.in_transaction:
                with contextlib.suppress(sqlite3.Error):
                    conn.execute("ROLLBACK")
            raise self._explain(exc) from None

    def put(self, row: Mapping[str, Any], release: str | None = None) -> None:
        """Insert (or replace) one run's row, in one transaction.

        ``row`` holds column values; JSON columns may be given as Python data. ``release``: a batch id
        whose claim on the run is dropped in the same transaction.
        """
        values = []
        for c in COLUMNS:
            v = row.get(c)
            if c in _JSON_COLUMNS and v is not None and not isinstance(v, str):
                from singval.runs.outputs import jsonable

                v = json.dumps(jsonable(v), sort_keys=True)
            values.append(_clean(v))
        unknown = set(row) - set(COLUMNS)
        if unknown:
            raise ValueError(f"unknown columns {sorted(unknown)}")
        cols = ", ".join(COLUMNS)
        more = [("DELETE FROM claims WHERE run_key = ? AND batch_id = ?", (row["run_key"], release))] if release else []
        self._write(f"INSERT OR REPLACE INTO runs ({cols}) VALUES ({', '.join('?' * len(COLUMNS))})", values, *more)

    # ------------------------------------------------------------------------------------- claims
    # (claiming itself: singval.runs.batch.claims)

    def release(self, batch_id: str) -> None:
        """Drop every claim of ``batch_id`` (its batch ends)."""
        self._write("DELETE FROM claims WHERE batch_id = ?", (batch_id,))

    def begin_batch(self, *, argv: list[str] | None, executor: str, workers: int, planned: int, skipped: int) -> str:
        """Record the start of a batch; returns its id."""
        bid = time.strftime("%Y%m%d-%H%M%S-") + uuid.uuid4().hex[:6]
        self._write("INSERT INTO batches (batch_id, started, status, argv, executor, workers, planned, skipped, ran, "
                    "failed, host) VALUES (?, ?, 'running', ?, ?, ?, ?, ?, 0, 0, ?)",
                    (bid, _now(), json.dumps(argv or []), executor, workers, planned, skipped, socket.gethostname()))
        return bid

    def end_batch(self, batch_id: str, *, status: str, ran: int, failed: int, wall_time: float,
                  skipped: int | None = None) -> None:
        """Record the end of a batch (``done`` or ``interrupted``) and drop its claims."""
        self._write("UPDATE batches SET finished = ?, status = ?, ran = ?, failed = ?, wall_time = ?, "
                    "skipped = COALESCE(?, skipped) WHERE batch_id = ?",
                    (_now(), status, ran, failed, wall_time, skipped, batch_id),
                    ("DELETE FROM claims WHERE batch_id = ?", (batch_id,)))

    # -------------------------------------------------------------------------------------- reads

    def _read(self, sql: str, params: Iterable[Any] = ()) -> list[dict]:
        try:
            return [dict(r) for r in self.conn.execute(sql, tuple(params)).fetchall()]
        except sqlite3.Error as exc:
            raise self._explain(exc) from None

    def get(self, key: str) -> dict | None:
        """The row of run ``key`` (JSON columns decoded), or None."""
        rows = self._read("SELECT * FROM runs WHERE run_key = ?", (key,))
        return decode(rows[0]) if rows else None

    def rows(self, keys: Iterable[str] | None = None) -> list[dict]:
        """All rows (or those of ``keys``, in that order), JSON columns decoded."""
        if keys is None:
            return [decode(r) for r in self._read("SELECT * FROM runs ORDER BY finished, run_key")]
        keys = list(keys)
        found = {r["run_key"]: decode(r) for r in self._read(
            f"SELECT * FROM runs WHERE run_key IN ({', '.join('?' * len(keys))})", keys)} if keys else {}
        return [found[k] for k in keys if k in found]

    def count(self) -> int:
        """Number of run rows."""
        return int(self._read("SELECT COUNT(*) AS n FROM runs")[0]["n"])

    def batches(self) -> list[dict]:
        return self._read("SELECT * FROM batches ORDER BY started")

    def meta(self) -> dict:
        return {r["key"]: r["value"] for r in self._read("SELECT key, value FROM meta")}


def decode(row: Mapping[str, Any]) -> dict:
    """A row with its JSON columns parsed."""
    out = dict(row)
    for c in _JSON_COLUMNS:
        v = out.get(c)
        if isinstance(v, str):
            with contextlib.suppress(ValueError):
                out[c] = json.loads(v)
    return out
