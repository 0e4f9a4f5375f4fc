"""Atomic file writes: write to a hidden temporary file next to the target, then rename it into place.

A crash or an exception mid-write leaves the earlier file (if any) unchanged and no partial file.
Standard library only, so every layer may use it.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_target"]


@contextmanager
def atomic_target(path: str | os.PathLike, *, suffix: str | None = None, mode: int = 0o644) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on normal exit, chmod it to ``mode`` and rename it to ``path``.

    Parameters
    ----------
    path : str or PathLike
        The final file.
    suffix : str, optional
        Suffix of the temporary file (default ``".tmp" + path.suffix``, so writers that choose a format by
        the extension still see it).
    mode : int
        Permissions of the final file (``mkstemp`` creates 0600).

    Yields
    ------
    Path
        Write the content there. On an exception the temporary file is removed and the exception propagates.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}" if suffix is None else suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
