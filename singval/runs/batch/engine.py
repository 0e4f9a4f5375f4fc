"""The batch loop: skip the runs the store already holds, run the others on an executor, write one
row per finished run (in one transaction, as soon as it finishes).

Resuming: a run is skipped when its row exists and (for a run that produced a folder) the folder its
row names is still there; everything else runs again — runs of an interrupted or killed batch have no row.
Recorded failures (``crashed``, ``error``, ``timeout``) are kept unless ``retry_failed``.
"""

from __future__ import annotations

import glob
import hashlib
import json
import logging
import os
import shutil
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from singval.progressbar import progress_enabled
from singval.runs.batch.executors import INTERRUPTED, Task
from singval.runs.batch.plan import RunSpec, _canonical
from singval.runs.batch.progress import NotebookBatchProgress
from singval.runs.batch.store import COLUMNS, FAILED, ResultStore

__all__ = ["BatchSummary", "plan_status", "row_for", "run_batch"]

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
    for pattern in (f".{folder}.partial-*", f".{folder}.old-*"):
        for p in glob.glob(os.path.join(glob.escape(str(out_dir)), pattern)):
            log.info("removing the leftover %s of an interrupted run", p)
            shutil.rmtree(p, ignore_errors=True)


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

    Returns
    -------
    BatchSummary
        ``interrupted`` is set (and the in-flight runs are stopped, unrecorded) on KeyboardInterrupt.
    """
    out_dir = Path(out_dir).absolute()
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    summary = BatchSummary(planned=len(specs), keys=[s.key for s in specs])
    existing = {r["run_key"]: r for r in store.rows([s.key for s in specs])}
    todo: list[RunSpec] = []
    for s in specs:
        st = plan_status(s, existing.get(s.key), out_dir, force=force, retry_failed=retry_failed)
        if st == "skip":
            summary.skipped += 1
        else:
            todo.append(s)
    by_key = {s.key: s for s in todo}
    summary.batch_id = store.begin_batch(argv=argv, executor=getattr(executor, "name", "?"),
                                         workers=int(getattr(executor, "workers", 0) or 0), planned=len(specs),
                                         skipped=summary.skipped)
    tasks = []
    for s in todo:
        _clean_stale(out_dir, s.folder)
        folder = out_dir / s.folder
        tasks.append(Task(key=s.key, spec=s.to_json(), out=str(folder), force=folder.exists(),
                          log_path=str(out_dir / "_logs" / f"{s.folder}.log")))
    if progress is None and progress_enabled():  # in Jupyter: a tqdm bar instead of nothing
        progress = NotebookBatchProgress()
    if progress is not None:
        progress.start(len(tasks), summary.skipped, executor.describe() if hasattr(executor, "describe") else "")
    recorded: set[str] = set()
    try:
        if tasks:
            for task, fields in executor.run(tasks, on_start=(lambda t: progress.started(by_key[t.key].label))
                                             if progress is not None else None):
                spec = by_key[task.key]
                if fields.get("status") == INTERRUPTED:  # e.g. Ctrl-C reached the run first: no row
                    summary.interrupted = True
                    if progress is not None:
                        progress.finished(spec.label, fields, failed=True)
                    continue
                row = row_for(spec, fields, summary.batch_id)
                store.put(row)
                recorded.add(task.key)
                summary.ran += 1
                summary.statuses[str(row.get("status"))] += 1
                bad = row.get("status") in FAILED
                summary.failed += int(bad)
                if progress is not None:
                    progress.finished(spec.label, row, failed=row.get("status") != "certified")
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        status = "interrupted" if summary.interrupted else "done"
        if summary.interrupted:
            # stop what still runs, then remove the staging folders of the runs that did not finish
            # (a run stopped hard, e.g. inside a solver call, cannot remove its own)
            try:
                executor.close()
            except Exception as exc:
                log.warning("stopping the executor: %s", exc)
            for t in tasks:
                if t.key not in recorded:
                    _clean_stale(out_dir, Path(t.out).name)
        if progress is not None:
            progress.close()
        summary.wall_time = time.perf_counter() - t0
        try:
            store.end_batch(summary.batch_id, status=status, ran=summary.ran, failed=summary.failed,
                            wall_time=summary.wall_time)
        except Exception as exc:  # the rows are what matters
            log.warning("could not record the end of the batch: %s", exc)
    return summary


def describe_plan(specs: Sequence[RunSpec], store: ResultStore | None, out_dir: str | Path, *, force: bool = False,
                  retry_failed: bool = False) -> list[dict]:
    """One dict per planned run: key, label, folder and what a batch would do (for ``--dry-run``)."""
    rows = {r["run_key"]: r for r in store.rows([s.key for s in specs])} if store is not None else {}
    return [{"key": s.key, "label": s.label, "folder": s.folder,
             "action": plan_status(s, rows.get(s.key), Path(out_dir).absolute(), force=force,
                                   retry_failed=retry_failed),
             "overrides": json.dumps(list(s.overrides))} for s in specs]
