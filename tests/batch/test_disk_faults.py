"""Faults on disk: a full or read-only output file system, a corrupt or newer results database.

Each gives one clear line (exit 2) and leaves earlier results as they were. ENOSPC / EROFS are real
(a tiny tmpfs) when this process may mount one (root), and injected ``OSError``s otherwise.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from singval.runs import folder as folder_mod
from singval.runs import outputs
from singval.runs.batch.store import ResultStore

from .conftest import BAR, TINY, cli, rows

TINY_RUN = [*TINY, "--set", "constraints.0.k=2", "--solver", "SCS"]


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _tree(p: Path) -> dict[str, str]:
    return {str(f.relative_to(p)): _sha(f) for f in sorted(p.rglob("*")) if f.is_file()}


def _one_error_line(r) -> str:
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2, r.output
    assert lines and lines[-1].startswith("error:") and "Traceback" not in r.output, r.output
    return lines[-1]


@contextlib.contextmanager
def tmpfs(path: Path, size_kb: int, readonly: bool = False):
    """A tmpfs of ``size_kb`` kB at ``path`` (skips the test where mounting is not allowed)."""
    path.mkdir(parents=True, exist_ok=True)
    opts = f"size={size_kb}k" + (",ro" if readonly else "")
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)],
                                                       capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root); the injected-OSError tests cover the same paths")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def _fill(path: Path, leave: int) -> None:
    """Fill the file system of ``path`` up, then free ``leave`` bytes."""
    with open(path, "wb") as fh:
        try:
            while True:
                fh.write(b"\0" * 65536)
                fh.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    os.truncate(path, max(0, path.stat().st_size - leave))


@pytest.fixture(scope="module")
def earlier(tmp_path_factory) -> Path:
    """A finished run folder (the 'earlier result' that --force must not lose)."""
    out = tmp_path_factory.mktemp("earlier") / "run"
    r = cli("run", BAR, *TINY_RUN, "--out", out, "--quiet")
    assert r.exit_code == 0, r.output
    return out


def test_full_disk_mid_write_keeps_the_earlier_folder(earlier, monkeypatch):
    before = _tree(earlier)
    real = outputs.write_json

    def full(path, data, *a, **kw):
        if Path(path).name == "result.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, data, *a, **kw)

    monkeypatch.setattr("singval.runs.runner.write_json", full)
    line = _one_error_line(cli("run", BAR, *TINY_RUN, "--out", earlier, "--force", "--quiet"))
    assert str(earlier) in line and "the file system is full" in line and "Errno 28" in line
    assert _tree(earlier) == before  # the earlier result, byte for byte
    assert not [p for p in earlier.parent.iterdir() if ".partial-" in p.name or ".old-" in p.name]


def test_read_only_output_folder_injected(tmp_path, monkeypatch):
    def ro(*a, **kw):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), kw.get("dir"))

    monkeypatch.setattr(folder_mod.tempfile, "mkdtemp", ro)
    line = _one_error_line(cli("run", BAR, *TINY_RUN, "--out", tmp_path / "o", "--quiet"))
    assert f"{tmp_path / 'o'}: cannot write the run folder: the file system is read-only" in line
    assert not (tmp_path / "o").exists()


def test_real_full_and_read_only_file_systems(tmp_path, earlier):
    size_kb = sum(f.stat().st_size // 1024 + 8 for f in earlier.rglob("*") if f.is_file()) + 256
    with tmpfs(tmp_path / "full", size_kb) as mnt:
        shutil.copytree(earlier, mnt / "run")
        _fill(mnt / "filler", leave=16 * 1024)  # room for the staging folder and its log, not for the outputs
        before = _tree(mnt / "run")
        line = _one_error_line(cli("run", BAR, *TINY_RUN, "--out", mnt / "run", "--force", "--quiet"))
        assert "cannot write the run folder: the file system is full" in line
        assert _tree(mnt / "run") == before
        assert sorted(p.name for p in mnt.iterdir()) == ["filler", "run"]  # no staging left
        # a batch there: its output folder can be created, the run cannot write its outputs: a recorded error
        r = cli("batch", BAR, *TINY, "--out", mnt / "batch", "--db", tmp_path / "r.sqlite", "--quiet")
        assert r.exit_code == 1 and "1 run (1 error)" in r.output and "Traceback" not in r.output, r.output
        (row,) = rows(tmp_path / "r.sqlite")
        assert row["status"] == "error" and "cannot write the run folder: the file system is full" in row["error"]
        assert not [p for p in (mnt / "batch").iterdir() if p.name.startswith(".")]  # no staging left
    with tmpfs(tmp_path / "ro", 64, readonly=True) as mnt:
        line = _one_error_line(cli("run", BAR, *TINY_RUN, "--out", mnt / "o", "--quiet"))
        assert "the file system is read-only" in line
        line = _one_error_line(cli("batch", BAR, *TINY, "--out", mnt / "b", "--db", tmp_path / "r2.sqlite"))
        assert f"{mnt / 'b'}: cannot write the batch's output folder (Read-only file system)" in line


def test_batch_output_unwritable_leaves_the_store_as_it_was(tmp_path, monkeypatch):
    db = tmp_path / "r.sqlite"
    with ResultStore(db) as st:
        st.put({"run_key": "k1", "problem_key": "p", "config_hash": "c", "status": "certified",
                "config_json": {"a": 1}, "objective": 1.5})
    before = rows(db)

    def full(*a, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("singval.runs.batch.engine.tempfile.mkstemp", full)
    line = _one_error_line(cli("batch", BAR, *TINY, "--out", tmp_path / "o", "--db", db))
    assert f"{tmp_path / 'o'}: cannot write the batch's output folder (No space left on device)" in line
    assert rows(db) == before


def test_corrupt_and_newer_databases_are_left_untouched(tmp_path):
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"SQLite format 3\0" + os.urandom(4096))  # the header of a database, then garbage
    newer = tmp_path / "newer.sqlite"
    with ResultStore(newer) as st:
        st.put({"run_key": "k1", "problem_key": "p", "config_hash": "c", "status": "certified",
                "config_json": {"a": 1}})
    con = sqlite3.connect(newer)
    con.execute("UPDATE meta SET value = '2' WHERE key = 'schema_version'")
    con.execute("DROP TABLE claims")  # a newer layout: this singval must not add its tables to it
    con.commit()
    con.close()
    sums = {p: _sha(p) for p in (junk, newer)}
    for db, msg in ((junk, "not a singval results database"), (newer, "written by a newer singval (schema 2")):
        for cmd in (["batch", BAR, *TINY, "--out", tmp_path / "o"], ["report", "--out", tmp_path / "rep"]):
            line = _one_error_line(cli(*cmd, "--db", db))
            assert str(db) in line and msg in line, line
    assert {p: _sha(p) for p in (junk, newer)} == sums
    con = sqlite3.connect(newer)
    assert [r[0] for r in con.execute("SELECT run_key FROM runs")] == ["k1"]
    assert "claims" not in {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
    con.close()
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_staging_of_a_killed_run_is_removed_by_the_next_run(tmp_path):
    """``kill -9`` mid-run leaves the hidden staging folder; the next run to the same --out removes it, and
    leaves alone a staging folder whose process still runs (another run writing there now)."""
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "run"
    stale = tmp_path / ".run.partial-dead1234"
    stale.mkdir()
    (stale / folder_mod.MARKER).write_text(f"singval run folder\nstaged by pid {dead.pid} 1\n")
    (stale / "run.log").write_text("half")
    live = tmp_path / ".run.partial-live1234"
    live.mkdir()
    (live / folder_mod.MARKER).write_text(f"singval run folder\nstaged by pid {os.getpid()} "
                                          f"{folder_mod._pid_start(os.getpid())}\n")
    r = cli("run", BAR, *TINY_RUN, "--out", out, "--quiet")
    assert r.exit_code == 0, r.output
    assert not stale.exists() and live.is_dir() and (out / "result.json").is_file()
    assert (out / folder_mod.MARKER).read_text().startswith("singval run folder")
