"""Progress of a batch on the terminal: a rich bar (done / failed / remaining, ETA) and one line per
finished run. Each run's own log is its folder's ``run.log`` (and ``_logs/<folder>.log`` for the
run's process output)."""

from __future__ import annotations

import time

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from singval.progressbar import ProgressBar

__all__ = ["BatchProgress", "NotebookBatchProgress", "format_done"]

_STYLE = {"certified": "green", "bound_violated": "yellow", "infeasible": "yellow", "solver_error": "red",
          "invalid": "red", "crashed": "bold red", "error": "bold red", "timeout": "red"}


def _num(v, spec: str) -> str:
    try:
        return format(float(v), spec)
    except (TypeError, ValueError):
        return "-"


def format_done(label: str, row: dict) -> str:
    """One line for a finished run."""
    st = row.get("status")
    if st in ("certified", "bound_violated"):
        facts = (f"objective {_num(row.get('objective'), '.7g')}, "
                 f"max distortion {_num(row.get('max_distortion'), '.5g')}"
                 f", {row.get('iterations')} it, {_num(row.get('total_time'), '.1f')} s")
    else:
        facts = (row.get("message") or "").splitlines()[0][:160] if row.get("message") else ""
    return f"{st:<14} {label}: {facts}"


class BatchProgress:
    """Callbacks of :func:`singval.runs.batch.engine.run_batch` drawing a rich progress bar.

    Parameters
    ----------
    console : Console, optional
        Default: stderr.
    quiet : bool
        Draw nothing.
    """

    def __init__(self, console: Console | None = None, quiet: bool = False) -> None:
        self.console = console or Console(stderr=True, highlight=False, soft_wrap=True)
        self.quiet = quiet
        self.progress: Progress | None = None
        self.task: TaskID = TaskID(0)  # set with the bar (self.progress) and only used when there is one
        self.done = self.failed = self.running = 0
        self.total = 0
        self.t0 = time.perf_counter()

    def _desc(self) -> str:
        left = self.total - self.done - self.failed
        return (f"[green]{self.done} done[/] [red]{self.failed} failed[/] {left} remaining "
                f"({self.running} in flight)")

    def start(self, total: int, skipped: int, executor: str) -> None:
        self.total = total
        if self.quiet:
            return
        self.console.print(f"batch: {total + skipped} run(s) planned, {skipped} already in the results, "
                           f"{total} to run ({executor})")
        if total:
            self.progress = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                                     MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("ETA"),
                                     TimeRemainingColumn(), console=self.console, transient=False)
            self.progress.start()
            self.task = self.progress.add_task(self._desc(), total=total)

    def add(self, n: int) -> None:
        """``n`` more runs to do (taken over from another batch that went away)."""
        self.total += n
        if self.progress is not None:
            self.progress.update(self.task, total=self.total, description=self._desc())

    def note(self, text: str) -> None:
        """One line for the user (e.g. waiting for another batch)."""
        if self.quiet:
            return
        (self.progress.console if self.progress is not None else self.console).print(f"note: {escape(text)}")

    def started(self, label: str) -> None:
        self.running += 1
        if self.progress is not None:
            self.progress.update(self.task, description=self._desc())

    def finished(self, label: str, row: dict, failed: bool) -> None:
        self.running = max(0, self.running - 1)
        if failed:
            self.failed += 1
        else:
            self.done += 1
        if self.quiet:
            return
        line = format_done(label, row)
        style = _STYLE.get(str(row.get("status")), "")
        n = self.done + self.failed
        text = f"[{n}/{self.total}] {escape(line)}"
        if self.progress is not None:
            self.progress.console.print(f"[{style}]{text}[/]" if style else text)
            self.progress.update(self.task, advance=1, description=self._desc())
        else:
            self.console.print(text)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


class NotebookBatchProgress:
    """The callbacks of :class:`BatchProgress` as a ``tqdm.auto`` bar (what :func:`run_batch` uses in Jupyter)."""

    def __init__(self) -> None:
        self.bar = ProgressBar(None, "batch", progress=True, unit="run")
        self.done = self.failed = 0

    def start(self, total: int, skipped: int, executor: str) -> None:
        self.bar.close()
        self.bar = ProgressBar(total, f"batch ({skipped} already done)", progress=True, unit="run")

    def started(self, label: str) -> None:
        """Nothing to draw until a run ends."""

    def finished(self, label: str, row: dict, failed: bool) -> None:
        self.failed += int(failed)
        self.done += int(not failed)
        self.bar.update(1, last=f"{label}: {row.get('status')}", done=self.done, failed=self.failed)

    def close(self) -> None:
        self.bar.close()
