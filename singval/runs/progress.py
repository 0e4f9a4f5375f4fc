"""Progress of a run: one line per solve on stderr (rich) and in the folder's ``run.log``, plus the
``singval`` loggers' records and Python warnings raised during the run."""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

__all__ = ["Reporter", "format_row"]

#: Warnings that say nothing about the run (CVXPY's note on (m, d, d) expressions).
_NOISE = ("expression with dimension greater than 2",)


def _fmt(v: Any, spec: str) -> str:
    try:
        return format(float(v), spec)
    except (TypeError, ValueError):
        return "-"


def format_row(row: dict) -> str:
    """One progress line: phase, index, objective, certified max distortion, flips, k, elapsed time."""
    parts = [f"{row.get('phase', '?')!s:>9} {int(row.get('index', 0) or 0):3d}"]
    if row.get("outer") is not None:
        parts.append(f"step {int(row['outer']):2d}  k {_fmt(row.get('k'), '.6g'):>9}")
    parts.append(f"objective {_fmt(row.get('objective'), '.8g'):>14}")
    parts.append(f"max distortion {_fmt(row.get('max_distortion'), '.6g'):>9}")
    if row.get("flips") is not None:
        parts.append(f"flips {int(row['flips'])}")
    st = row.get("status")
    if st and st != "optimal":
        parts.append(str(st))
    parts.append(f"{_fmt(row.get('elapsed'), '.1f')} s")
    return "  ".join(parts)


class Reporter:
    """Collects progress rows; prints each on stderr and writes it to ``run.log``.

    Parameters
    ----------
    log_path : Path
        ``run.log`` (created).
    console : rich.console.Console or None
        Where to print; ``None``: a stderr console.
    quiet : bool
        No progress lines (warnings are still shown).
    """

    def __init__(self, log_path: Path, console: Console | None = None, quiet: bool = False) -> None:
        self.rows: list[dict] = []
        self.warnings: list[str] = []
        self.console = None if quiet else (console or Console(stderr=True, highlight=False, soft_wrap=True))
        # warnings are shown even when quiet
        self._warn_console = self.console or Console(stderr=True, highlight=False, soft_wrap=True)
        self.t0 = time.perf_counter()
        self.log_path = Path(log_path)
        self._handler = logging.FileHandler(self.log_path, encoding="utf-8")
        self._handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)-7s %(name)s: %(message)s"))
        self._handler.setLevel(logging.INFO)
        self._logger = logging.getLogger("singval")
        self._old_level = self._logger.level
        self._logger.addHandler(self._handler)
        if self._logger.getEffectiveLevel() > logging.INFO:
            self._logger.setLevel(logging.INFO)
        self.log = logging.getLogger("singval.runs.progress")

    def __call__(self, row: dict) -> None:
        """The apps' ``progress`` callback."""
        row = dict(row)
        self.rows.append(row)
        line = format_row(row)
        self.log.info(line)
        if self.console is not None:
            self.console.print(escape(line))

    def say(self, text: str, style: str | None = None) -> None:
        """A message for the user (stderr) and the log."""
        self.log.info(text)
        if self.console is not None:
            self.console.print(escape(text), style=style)

    @contextmanager
    def capture_warnings(self) -> Iterator[None]:
        """Record Python warnings raised inside (they go to the log, stderr and ``result.json``)."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                yield
            finally:
                seen = set()
                for w in caught:
                    text = f"{w.category.__name__}: {w.message}"
                    if text in seen or issubclass(w.category, DeprecationWarning) or any(
                            n in str(w.message) for n in _NOISE):
                        continue
                    seen.add(text)
                    self.warnings.append(text)
                    self.log.info("warning: %s", text)  # run.log only: the console line below is the user's copy
                    self._warn_console.print(f"warning: {escape(text)}", style="yellow")

    def close(self) -> None:
        """Detach from logging and close ``run.log``."""
        self._logger.removeHandler(self._handler)
        self._logger.setLevel(self._old_level)
        self._handler.close()
