"""Batches of runs: configs × sweep values × solvers × tolerance presets, resumable, one SQLite row per run.

- :mod:`~singval.runs.batch.plan`: the cartesian product and the run identity keys;
- :mod:`~singval.runs.batch.store`: the SQLite results store (WAL, versioned schema);
- :mod:`~singval.runs.batch.executors`: ``local`` (a process per run) and ``dask`` executors;
- :mod:`~singval.runs.batch.process`: one run in its own child process (start, poll, stop, kill);
- :mod:`~singval.runs.batch.engine`: the resumable loop;
- :mod:`~singval.runs.batch.compare`: one config over solvers and presets, as a table;
- :mod:`~singval.runs.batch.report`: the Markdown/HTML report with plots (``report_plots``, ``report_markup``).
"""

from singval.runs.batch.engine import BatchSummary, describe_plan, run_batch
from singval.runs.batch.executors import (
           DASK_INSTALL_HINT,
           DaskExecutor,
           ExecutorError,
           LocalExecutor,
           default_workers,
           make_executor,
)
from singval.runs.batch.plan import RunSpec, Sweep, parse_list, parse_sweep, plan_batch
from singval.runs.batch.store import SCHEMA_VERSION, ResultStore, StoreError

__all__ = ["DASK_INSTALL_HINT", "SCHEMA_VERSION", "BatchSummary", "DaskExecutor", "ExecutorError", "LocalExecutor",
           "ResultStore", "RunSpec", "StoreError", "Sweep", "default_workers", "describe_plan", "make_executor",
           "parse_list", "parse_sweep", "plan_batch", "run_batch"]
