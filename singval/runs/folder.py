"""Output folders that appear whole or not at all.

A run writes into a hidden staging folder next to its destination and renames it into place at the
end, so an interrupted or failed run leaves no partial folder, and an earlier result is replaced only
on request (``force``) and only once the new one is complete.
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path

from singval.errors import ConfigError, OutputError

__all__ = ["DISK_ERRNOS", "MARKER", "StagedFolder", "check_destination", "output_error"]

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
        self.path = self.out.parent / f".{self.out.name}.partial-"  # until created
        self.committed: Path | None = None
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.path = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.partial-", dir=self.out.parent))
            os.chmod(self.path, 0o755)
            (self.path / MARKER).write_text("singval run folder\n", encoding="utf-8")
        except OSError as exc:
            if self.path.is_dir():
                self.discard()
            raise output_error(self.out, exc) from None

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
            backup = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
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
