"""Progress bars for long work in Jupyter (``tqdm.auto``); silent elsewhere.

The CLI prints its own progress lines (``singval.runs.progress``) and logs; in a notebook those are
plain text, so loops, phase-I ladders and batches show a ``tqdm`` widget instead. Whether a bar is
shown: the ``progress`` argument when given, else the ``SINGVAL_PROGRESS`` environment variable
(``1``/``0``), else "running in a Jupyter kernel".
"""

from __future__ import annotations

import os
from types import TracebackType
from typing import Any

__all__ = ["ProgressBar", "in_notebook", "progress_enabled"]


def in_notebook() -> bool:
    """Whether the code runs in a Jupyter kernel (IPython's ``ZMQInteractiveShell``)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def progress_enabled(progress: bool | None = None) -> bool:
    """Resolve a ``progress`` option: explicit value, else ``SINGVAL_PROGRESS``, else :func:`in_notebook`."""
    if progress is not None:
        return bool(progress)
    env = os.environ.get("SINGVAL_PROGRESS", "").strip().lower()
    if env in ("1", "true", "yes", "on"):
        return True
    if env in ("0", "false", "no", "off"):
        return False
    return in_notebook()


class ProgressBar:
    """A ``tqdm.auto`` bar when enabled, a no-op otherwise; usable as a context manager.

    Parameters
    ----------
    total : int, optional
        Expected steps (``None``: unknown, a counter).
    desc : str
        Label.
    progress : bool, optional
        See :func:`progress_enabled`.
    unit : str
    """

    def __init__(self, total: int | None, desc: str, *, progress: bool | None = None, unit: str = "it") -> None:
        self._bar: Any = None
        if progress_enabled(progress):
            from tqdm.auto import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, leave=True)

    @property
    def active(self) -> bool:
        """Whether a bar is shown."""
        return self._bar is not None

    def update(self, n: int = 1, desc: str | None = None, **postfix: Any) -> None:
        """Advance by ``n``; ``desc`` relabels the bar, ``postfix`` shows facts (e.g. ``objective=1.2``)."""
        if self._bar is None:
            return
        if desc is not None:
            self._bar.set_description_str(desc, refresh=False)
        if postfix:
            self._bar.set_postfix({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in postfix.items()},
                                  refresh=False)
        self._bar.update(n)

    def close(self) -> None:
        """Finish the bar (idempotent)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
