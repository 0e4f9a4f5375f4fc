"""Output folders that appear whole or not at all.

A run writes into a hidden staging folder next to its destination and renames it into place at the
end, so an interrupted or failed run leaves no partial folder (one killed with ``kill -9`` leaves its
staging folder, which the next run to the same destination removes: the marker file names the pid),
and an earlier result is replaced only on request (``force``) and only once the new one is complete.
"""

from __future__ import annotations

import errno
import glob
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path

from singval.errors import ConfigError, OutputError

__all__ = ["DISK_ERRNOS", "MARKER", "StagedFolder", "check_destination", "discard_own_staging", "output_error",
           "remove_dead_staging", "staging_folders"]

log = logging.getLogger(__name__)

#: File every run folder holds, so ``force`` only ever replaces singval run folders.
MARKER = ".singval-run"


#: errno values that mean "this file system cannot take the output" (full, read-only, no permission, quota).
DISK_ERRNOS = frozenset({errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT, errno.EFBIG})


def output_error(out: Path, exc: OSError) -> OutputError:
    """The :class:`OutputError` for writing the run folder ``out`` failing with ``exc``."""
    why = {errno.ENOSPC: "the file system is full", errno.EDQUOT: "the disk quota is exceeded",
           errno.EROFS: "the file system is read-only", errno.EFBIG: "a file is too large for the file system"}.get(
        exc.errno or 0, exc.strerror or str(exc))
    return OutputError(f"{out}: cannot write the run folder: {why} ([Errno {exc.errno}] {exc.strerror}); nothing "
                       "was kept and earlier results are untouched; free some space or choose another --out")


def _pid_start(pid: int) -> str:
    """Start time of process ``pid`` (from /proc; ``?`` where there is none), to tell a reused pid apart."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return "?"


def _staging_marker(pid: int) -> str:
    """The marker text of a staging folder made by process ``pid`` (read back by :func:`_stager`)."""
    return f"singval run folder\nstaged by pid {pid} {_pid_start(pid)}\n"


def _stager(staging: Path) -> tuple[int, str] | None:
    """Pid and start time of the process that staged ``staging`` (from its marker), or None when unreadable."""
    try:
        words = (staging / MARKER).read_text(encoding="utf-8").split()
        i = words.index("pid")
        return int(words[i + 1]), words[i + 2]
    except (OSError, ValueError, IndexError):
        return None


def _stager_alive(staging: Path) -> bool:
    """Whether the process that wrote ``staging``'s marker still runs (unknown writers count as alive)."""
    who = _stager(staging)
    if who is None:
        return True
    pid, start = who
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    now = _pid_start(pid)
    return now == "?" or start == "?" or now == start


#: The kinds of hidden folder a run leaves beside its destination: its staging folder (``partial``) and, for
#: the moment of a forced replacement, the earlier result moved aside (``old``).
STAGING_KINDS = ("partial", "old")


def _staging_prefix(out: Path, kind: str = "partial") -> str:
    """Name prefix of ``out``'s staging folders (beside it, hidden): ``.<name>.<kind>-``."""
    return f".{out.name}.{kind}-"


def staging_folders(out: str | Path, kinds: tuple[str, ...] = ("partial",)) -> list[Path]:
    """The hidden folders beside ``out`` that belong to it: ``.<name>.partial-*`` (and ``.<name>.old-*``).

    The name is matched literally: glob characters in it (``run[1]``, ``k*``) match only themselves, so a
    sibling run's folders are never taken for this one's.

    Parameters
    ----------
    out : str or Path
        The run's destination folder (it need not exist).
    kinds : tuple of str
        Which of :data:`STAGING_KINDS` to list.

    Returns
    -------
    list of Path
        The existing entries, sorted.
    """
    out = Path(out).absolute()
    found: list[Path] = []
    for kind in kinds:
        if kind not in STAGING_KINDS:
            raise ValueError(f"staging kind {kind!r}: expected one of {STAGING_KINDS}")
        pattern = os.path.join(glob.escape(str(out.parent)), glob.escape(_staging_prefix(out, kind)) + "*")
        found += [Path(p) for p in glob.glob(pattern)]
    return sorted(found)


def remove_dead_staging(out: Path, keep: Path | None = None) -> list[Path]:
    """Remove the staging folders of ``out`` left by processes that are gone (a ``kill -9`` mid-run).

    Returns
    -------
    list of Path
        The folders removed.
    """
    out = Path(out).absolute()
    gone = []
    for p in staging_folders(out):
        if p != keep and p.is_dir() and not _stager_alive(p):
            log.info("removing %s, left by a run that was killed", p)
            shutil.rmtree(p, ignore_errors=True)
            gone.append(p)
    return gone


def discard_own_staging(out: Path) -> list[Path]:
    """Remove the staging folders of ``out`` that this process created (an interrupt before it got hold of one).

    Returns
    -------
    list of Path
        The folders removed.
    """
    out = Path(out).absolute()
    me = (os.getpid(), _pid_start(os.getpid()))
    mine = [p for p in staging_folders(out) if _stager(p) == me]
    for p in mine:
        shutil.rmtree(p, ignore_errors=True)
    return mine


def _is_run_folder(p: Path) -> bool:
    return (p / MARKER).is_file() or (p / "result.json").is_file()


def check_destination(out: Path, force: bool) -> None:
    """Refuse an existing destination unless ``force`` and it is a singval run folder (or empty).

    Raises
    ------
    ConfigError
        The folder exists (without ``force``), is a file, or is not a run folder.
    """
    out = Path(out)
    if not out.exists() and not out.is_symlink():
        return
    if not out.is_dir() or out.is_symlink():
        raise ConfigError(f"{out}: exists and is not a folder; choose another --out")
    if not force:
        raise ConfigError(f"{out}: the output folder already exists; pass --force to replace it, or choose "
                          "another --out")
    if any(out.iterdir()) and not _is_run_folder(out):
        raise ConfigError(f"{out}: exists and is not a singval run folder (no {MARKER} or result.json); refusing "
                          "to replace it even with --force; choose another --out")


class StagedFolder:
    """A staging folder ``<parent>/.<name>.partial-XXXX`` that :meth:`commit` renames to ``out``.

    Parameters
    ----------
    out : Path
        Destination folder.

    Raises
    ------
    OutputError
        The staging folder cannot be created (read-only or full file system, no permission).
    """

    def __init__(self, out: Path) -> None:
        self.out = Path(out).absolute()
        self.path = self.out.parent / _staging_prefix(self.out)  # until created
        self.committed: Path | None = None
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.path = Path(tempfile.mkdtemp(prefix=_staging_prefix(self.out), dir=self.out.parent))
            os.chmod(self.path, 0o755)
            (self.path / MARKER).write_text(_staging_marker(os.getpid()), encoding="utf-8")
        except OSError as exc:
            if self.path.is_dir():
                self.discard()
            raise output_error(self.out, exc) from None
        except BaseException:  # Ctrl-C / SIGTERM while staging: leave no folder behind
            if self.path.is_dir():
                self.discard()
            raise
        try:
            remove_dead_staging(self.out, keep=self.path)
        except BaseException:
            self.discard()
            raise

    def discard(self) -> None:
        """Delete the staging folder (after a failure or interruption)."""
        shutil.rmtree(self.path, ignore_errors=True)

    def commit(self, force: bool) -> Path:
        """Move the finished folder into place, replacing an earlier run folder only with ``force``.

        If the destination appeared meanwhile and ``force`` is off, the result is kept under a new
        name ``<out>-<timestamp>`` (never lost, never overwriting).

        Returns
        -------
        Path
            Where the folder now is.
        """
        target = self.out
        if target.exists():
            try:
                check_destination(target, force)
            except ConfigError:
                target = target.with_name(f"{target.name}-{time.strftime('%Y%m%d-%H%M%S')}")
                log.warning("%s appeared during the run; the result is kept in %s", self.out, target)
                os.rename(self.path, target)
                self.committed = target
                return target
            backup = Path(tempfile.mkdtemp(prefix=_staging_prefix(target, "old"), dir=target.parent))
            os.rmdir(backup)
            os.rename(target, backup)
            try:
                os.rename(self.path, target)
            except BaseException:
                os.rename(backup, target)
                raise
            shutil.rmtree(backup, ignore_errors=True)
        else:
            os.rename(self.path, target)
        self.committed = target
        return target
