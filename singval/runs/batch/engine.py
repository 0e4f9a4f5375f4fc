"""The batch loop: skip the runs the store already holds, run the others on an executor, write one
row per finished run (in one transaction, as soon as it finishes).

Resuming: a run is skipped when its row exists and (for a run that produced a folder) the folder its
row names is still there; everything else runs again — runs of an interrupted or killed batch have no row.
Recorded failures (``crashed``, ``error``, ``timeout``) are kept unless ``retry_failed``.

Batches sharing a store claim each run before starting it (:mod:`singval.runs.batch.claims`): a run
is run by one batch only; the others wait for its row.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from singval.errors import OutputError
from singval.progressbar import progress_enabled
from singval.runs.batch import claims
from singval.runs.batch.plan import RunSpec, _canonical
from singval.runs.batch.process import INTERRUPTED, Task
from singval.runs.batch.progress import NotebookBatchProgress
from singval.runs.batch.store import COLUMNS, FAILED, ResultStore
from singval.runs.folder import STAGING_KINDS, staging_folders
from singval.runs.signals import stop_on_signals

__all__ = ["BatchSummary", "check_out_dir", "describe_plan", "plan_status", "row_for", "run_batch"]

log = logging.getLogger(__name__)

#: Statuses that do not leave an output folder.
_NO_FOLDER = ("invalid", *FAILED)


@dataclass
class BatchSummary:
    """What a batch did.

    Attributes
    ----------
    planned, skipped, ran : int
        Runs in the plan, already in the store, run now.
    failed : int
        Runs of this batch that ended without a result (crashed, error, timeout).
    statuses : Counter
        Status -> count over the runs of this batch.
    wall_time : float
        Seconds.
    interrupted : bool
    keys : list of str
        Run keys of the plan, in order.
    batch_id : str or None
    """

    planned: int = 0
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    statuses: Counter = field(default_factory=Counter)
    wall_time: float = 0.0
    interrupted: bool = False
    keys: list[str] = field(default_factory=list)
    batch_id: str | None = None

    @property
    def exit_code(self) -> int:
        """0 when every run has a result, 1 when some crashed / errored / timed out, 130 interrupted."""
        if self.interrupted:
            return 130
        return 1 if self.failed else 0


def plan_status(spec: RunSpec, row: dict | None, out_dir: Path, *, force: bool = False,
                retry_failed: bool = False) -> str:
    """``skip`` or ``run`` (with the reason): ``run:new``, ``run:folder-missing``, ``run:retry``, ``run:force``."""
    if row is None:
        return "run:new"
    if force:
        return "run:force"
    if row.get("status") in FAILED:
        return "run:retry" if retry_failed else "skip"
    if row.get("status") in _NO_FOLDER or row.get("output_path") is None:
        return "skip"
    # the folder where the run wrote it (a later batch may use another --out)
    return "skip" if (Path(row["output_path"]) / "result.json").is_file() else "run:folder-missing"


def row_for(spec: RunSpec, fields: dict[str, Any], batch_id: str | None) -> dict[str, Any]:
    """The store row of a finished run: the plan's facts plus what the run reported."""
    import singval

    row: dict[str, Any] = {
        "run_key": spec.key,
        "problem_key": spec.problem,
        "config_hash": hashlib.sha256(_canonical(spec.resolved).encode()).hexdigest(),
        "batch_id": batch_id,
        "name": spec.name,
        "app": spec.app,
        "config_file": spec.config,
        "sweep": spec.sweep,
        "overrides": list(spec.overrides),
        "solver_requested": spec.solver,
        "preset": spec.preset,
        "config_json": spec.resolved,
        "singval_version": singval.__version__,
    }
    for k, v in fields.items():
        if k in COLUMNS and k not in row:
            row[k] = v
    if not row.get("solver") and spec.solver != "auto":
        row["solver"] = spec.solver
    return row


def _clean_stale(out_dir: Path, folder: str) -> None:
    """Remove staging leftovers of a run (``.<folder>.partial-*``, ``.<folder>.old-*``): the folder name holds
    the run key, so they can only be this run's."""
    for p in staging_folders(Path(out_dir) / folder, STAGING_KINDS):
        log.info("removing the leftover %s of an interrupted run", p)
        shutil.rmtree(p, ignore_errors=True)


def check_out_dir(out_dir: str | Path) -> Path:
    """Create the batch's output folder and check that files can be written in it.

    Raises
    ------
    OutputError
        The folder cannot be created or written (read-only or full file system, no permission).
    """
    out = Path(out_dir).absolute()
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".singval-probe-", dir=out)
        try:
            os.write(fd, b"singval\n")
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{out}: cannot write the batch's output folder ({exc.strerror or exc}); "
                          "free some space, fix its permissions or choose another --out") from None
    return out


def _task(spec: RunSpec, out_dir: Path) -> Task:
    _clean_stale(out_dir, spec.folder)  # claimed by this batch: leftovers can only be of a dead run
    folder = out_dir / spec.folder
    return Task(key=spec.key, spec=spec.to_json(), out=str(folder), force=folder.exists(),
                log_path=str(out_dir / "_logs" / f"{spec.folder}.log"))


@dataclass
class _Batch:
    """The state of one :func:`run_batch` call."""

    specs: dict[str, RunSpec]
    store: ResultStore
    out_dir: Path
    executor: Any
    progress: Any
    summary: BatchSummary
    recorded: set[str] = field(default_factory=set)
    started: list[Task] = field(default_factory=list)

    def run(self, keys: list[str]) -> None:
        """Run the claimed runs ``keys``; one row each as they finish (the claim released with it)."""
        tasks = [_task(self.specs[k], self.out_dir) for k in keys]
        self.started += tasks
        if not tasks:
            return
        progress = self.progress
        on_start = (lambda t: progress.started(self.specs[t.key].label)) if progress is not None else None
        for task, fields in self.executor.run(tasks, on_start=on_start):
            spec = self.specs[task.key]
            if fields.get("status") == INTERRUPTED:  # e.g. Ctrl-C reached the run first: no row
                self.summary.interrupted = True
                if progress is not None:
                    progress.finished(spec.label, fields, failed=True)
                continue
            row = row_for(spec, fields, self.summary.batch_id)
            self.store.put(row, release=self.summary.batch_id)
            self.recorded.add(task.key)
            self.summary.ran += 1
            self.summary.statuses[str(row.get("status"))] += 1
            self.summary.failed += int(row.get("status") in FAILED)
            if progress is not None:
                progress.finished(spec.label, row, failed=row.get("status") != "certified")

    def wait_for_others(self, keys: list[str], poll: float) -> None:
        """Block until no live batch but this one holds a claim on ``keys``."""
        told = False
        while holders := claims.holders(self.store, keys, cast(str, self.summary.batch_id)):
            if not told:
                h = holders[0]
                msg = (f"{len(holders)} run(s) are being run by another batch ({h['batch_id']}, pid {h['pid']} on "
                       f"{h['host']}); waiting for them")
                log.info(msg)
                if self.progress is not None and hasattr(self.progress, "note"):
                    self.progress.note(msg)
                told = True
            time.sleep(poll)

    def stop(self) -> None:
        """After an interruption: stop what still runs, remove the staging folders of unfinished runs
        (a run stopped hard, e.g. inside a solver call, cannot remove its own)."""
        try:
            self.executor.close()
        except Exception as exc:
            log.warning("stopping the executor: %s", exc)
        for t in self.started:
            if t.key not in self.recorded:
                _clean_stale(self.out_dir, Path(t.out).name)


def run_batch(
    specs: Sequence[RunSpec],
    store: ResultStore,
    out_dir: str | Path,
    executor: Any,
    *,
    force: bool = False,
    retry_failed: bool = False,
    progress: Any = None,
    argv: list[str] | None = None,
    poll: float = 0.5,
) -> BatchSummary:
    """Run the planned runs not yet in ``store``.

    Parameters
    ----------
    specs : RunSpec
        From :func:`singval.runs.batch.plan.plan_batch`.
    store : ResultStore
    out_dir : path
        Each run's folder is ``out_dir / spec.folder``; the processes' output goes to
        ``out_dir / "_logs" / <folder>.log``.
    executor : LocalExecutor or DaskExecutor
    force : bool
        Run everything again (rows and folders are replaced).
    retry_failed : bool
        Run again the runs recorded as crashed / error / timeout.
    progress : BatchProgress, optional
        Default: a ``tqdm`` bar in Jupyter (:class:`~singval.runs.batch.progress.NotebookBatchProgress`), else none.
    argv : list of str, optional
        The command line, recorded with the batch.
    poll : float
        Seconds between looks at the runs another batch on the same store is running.

    Returns
    -------
    BatchSummary
        ``interrupted`` is set (and the in-flight runs are stopped, unrecorded) on KeyboardInterrupt,
        SIGTERM or SIGHUP.

    Raises
    ------
    OutputError
        ``out_dir`` cannot be written (nothing was run).

    Notes
    -----
    Several batches may share one store and output folder: each run is claimed (in the store) by
    exactly one of them; the others wait for it and count it as skipped.
    """
    out_dir = check_out_dir(out_dir)
    t0 = time.perf_counter()
    summary = BatchSummary(planned=len(specs), keys=[s.key for s in specs])
    by_key = {s.key: s for s in specs}
    summary.batch_id = store.begin_batch(argv=argv, executor=getattr(executor, "name", "?"),
                                         workers=int(getattr(executor, "workers", 0) or 0), planned=len(specs),
                                         skipped=0)
    if progress is None and progress_enabled():  # in Jupyter: a tqdm bar instead of nothing
        progress = NotebookBatchProgress()
    state = _Batch(by_key, store, out_dir, executor, progress, summary)
    try:
        with stop_on_signals():
            _rounds(state, list(by_key), force=force, retry_failed=retry_failed, poll=poll)
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        if summary.interrupted:
            state.stop()
        if progress is not None:
            progress.close()
        summary.wall_time = time.perf_counter() - t0
        summary.skipped = summary.planned - summary.ran - (len(state.started) - len(state.recorded))
        try:
            store.end_batch(summary.batch_id, status="interrupted" if summary.interrupted else "done",
                            ran=summary.ran, failed=summary.failed, wall_time=summary.wall_time,
                            skipped=summary.skipped)
        except Exception as exc:  # the rows are what matters
            log.warning("could not record the end of the batch: %s", exc)
    return summary


def _rounds(state: _Batch, keys: list[str], *, force: bool, retry_failed: bool, poll: float) -> None:
    """Claim and run, then wait for the runs other batches hold and take over those still without a row."""
    first = True
    while keys and not state.summary.interrupted:
        def wanted(key: str, row: dict | None, f: bool = first) -> bool:
            # after waiting for another batch, its fresh rows count as done (no --force / --retry-failed again)
            return plan_status(state.specs[key], row, state.out_dir, force=force and f,
                               retry_failed=retry_failed and f) != "skip"

        mine, busy = claims.claim(state.store, keys, cast(str, state.summary.batch_id), wanted)
        if state.progress is not None:
            if first:
                skipped = len(keys) - len(mine) - len(busy)
                state.progress.start(len(mine), skipped, state.executor.describe()
                                     if hasattr(state.executor, "describe") else "")
            elif mine and hasattr(state.progress, "add"):
                state.progress.add(len(mine))
        state.run(mine)
        if busy and not state.summary.interrupted:
            state.wait_for_others(busy, poll)
        keys, first = busy, False


def describe_plan(specs: Sequence[RunSpec], store: ResultStore | None, out_dir: str | Path, *, force: bool = False,
                  retry_failed: bool = False) -> list[dict]:
    """One dict per planned run: key, label, folder and what a batch would do (for ``--dry-run``)."""
    rows = {r["run_key"]: r for r in store.rows([s.key for s in specs])} if store is not None else {}
    return [{"key": s.key, "label": s.label, "folder": s.folder,
             "action": plan_status(s, rows.get(s.key), Path(out_dir).absolute(), force=force,
                                   retry_failed=retry_failed),
             "overrides": json.dumps(list(s.overrides))} for s in specs]
