"""``singval batch``, ``singval compare``, ``singval report``: many runs, one results table.

No maths here: planning, storing and running live in :mod:`singval.runs.batch`.
Exit codes: 0 every run has a result, 1 some run crashed / errored / timed out, 2 bad input
(config, sweep, solver name, database, executor, an output folder that cannot be written), 130 interrupted
(Ctrl-C, SIGTERM or SIGHUP; the runs in flight are stopped and not recorded).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

__all__ = ["batch", "compare", "register", "report"]

_SWEEP_HELP = ("Sweep a config value: KEY=V1,V2,... (values read as YAML, like --set; repeat for a cartesian "
               "product). Commas inside [...] do not split; use ';' to separate values explicitly, e.g. "
               "--sweep 'mesh.counts=[15,3,3];[30,5,5]'.")

Configs = Annotated[list[Path], typer.Argument(help="YAML run config(s).", show_default=False)]
Solvers = Annotated[list[str] | None, typer.Option("--solvers", metavar="A,B", help="Solvers to run each config "
                                                   "with, comma-separated (default: each config's solver.name).")]
Presets = Annotated[list[str] | None, typer.Option("--presets", metavar="low,default,high",
                                                   help="Tolerance presets, comma-separated (default: each config's "
                                                        "solver.tolerance).")]
Sweeps = Annotated[list[str] | None, typer.Option("--sweep", metavar="KEY=V1,V2", help=_SWEEP_HELP)]
Sets = Annotated[list[str] | None, typer.Option("--set", "-s", metavar="KEY=VALUE",
                                                help="Override a value of every config (YAML; repeatable).")]
Executor = Annotated[str, typer.Option("--executor", "-e", help="local (a process per run on this machine) or dask "
                                                                "(dask.distributed; pip install 'singval\\[dask]').")]
Workers = Annotated[int | None, typer.Option("--workers", "-j", min=1, help="Parallel runs (default: the number of "
                                                                             "cores); the LocalCluster size for dask.")]
Scheduler = Annotated[str | None, typer.Option("--scheduler", metavar="ADDRESS",
                                               help="Join this Dask scheduler (tcp://host:8786) instead of starting "
                                                    "a LocalCluster; implies --executor dask.")]
ConnectTimeout = Annotated[float, typer.Option("--connect-timeout", min=0.1, help="Seconds to wait for the Dask "
                                                                                   "scheduler.")]
RunTimeout = Annotated[float | None, typer.Option("--timeout", min=0.1, help="Per-run time limit in seconds (the run "
                                                                             "is killed and recorded as timeout).")]
DbTimeout = Annotated[float, typer.Option("--db-timeout", min=0.0, help="Seconds to wait for a database locked by "
                                                                       "another process.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar or per-run lines.")]


def _err() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


def _fail(message: str, code: int = 2) -> None:
    _err().print(f"[bold red]error:[/] {escape(message)}")
    raise typer.Exit(code)


def _wide_console() -> Console:
    """stdout; 200 columns when it is not a terminal (tables in files and pipes stay whole)."""
    c = Console(highlight=False)
    return c if c.is_terminal else Console(highlight=False, width=200)


def _plan(configs, solvers, presets, sweeps, sets, skip_missing):
    """Validated plan (solver names checked); bad input exits 2."""
    from singval.errors import ConfigError
    from singval.runs.batch.plan import check_solvers, parse_list, plan_batch

    notes: list[str] = []
    try:
        solver_names = [s.upper() for s in parse_list(solvers, "solver name")]
        preset_names = parse_list(presets, "preset")
        specs = plan_batch(configs, solvers=solver_names, presets=preset_names, sweeps=sweeps or [],
                           overrides=sets or [], skip_missing=skip_missing, warn=notes)
        if solver_names:  # after the configs: probing the solvers imports CVXPY (~1 s), bad configs answer first
            from singval.solvers import usable_solvers

            usable = usable_solvers()
            bad = [s for s in solver_names if s not in usable]
            if bad:
                _fail(f"--solvers: unknown or unusable solver {bad[0]!r}; installed and usable here: "
                      f"{', '.join(usable) or 'none'}")
        check_solvers(specs)
    except ConfigError as exc:
        _fail(str(exc))
    for n in notes:
        _err().print(f"[yellow]note:[/] {escape(n)}")
    if not specs:
        _fail("nothing to run: every config was left out")
    return specs


def _store(db: Path, timeout: float, readonly: bool = False):
    from singval.runs.batch.store import ResultStore, StoreError

    try:
        return ResultStore(db, timeout=timeout, readonly=readonly)
    except StoreError as exc:
        _fail(str(exc))


def _executor(kind, workers, scheduler, connect_timeout, timeout):
    from singval.runs.batch.executors import ExecutorError, make_executor

    if scheduler and kind == "local":
        kind = "dask"
    try:
        return make_executor(kind, workers=workers, scheduler=scheduler, connect_timeout=connect_timeout,
                             timeout=timeout)
    except ExecutorError as exc:
        _fail(str(exc))


def _run(specs, store, out, executor, *, force=False, retry_failed=False, quiet=False):
    from singval.errors import OutputError
    from singval.runs.batch.engine import run_batch
    from singval.runs.batch.progress import BatchProgress
    from singval.runs.batch.store import StoreError

    try:
        return run_batch(specs, store, out, executor, force=force, retry_failed=retry_failed,
                         progress=BatchProgress(console=_err(), quiet=quiet), argv=["singval", *sys.argv[1:]])
    except (StoreError, OutputError) as exc:
        _fail(str(exc))
    finally:
        executor.close()


def batch(
    configs: Configs,
    solvers: Solvers = None,
    sweep: Sweeps = None,
    presets: Presets = None,
    set_: Sets = None,
    db: Annotated[Path | None, typer.Option("--db", help="SQLite results file (default: OUT/results.sqlite).")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder of the run folders.")] = Path("runs/batch"),
    executor: Executor = "local",
    workers: Workers = None,
    scheduler: Scheduler = None,
    connect_timeout: ConnectTimeout = 10.0,
    timeout: RunTimeout = None,
    retry_failed: Annotated[bool, typer.Option("--retry-failed", help="Run again the runs recorded as crashed, "
                                                                      "error or timeout.")] = False,
    force: Annotated[bool, typer.Option("--force", "-f", help="Run everything again, replacing rows and "
                                                              "folders.")] = False,
    skip_missing: Annotated[bool, typer.Option("--skip-missing", help="Leave out configs that lack a --sweep key "
                                                                      "(default: error).")] = False,
    dry_run: Annotated[bool, typer.Option("--dry-run", "-n", help="Print the plan (and what would be skipped); run "
                                                                  "nothing.")] = False,
    db_timeout: DbTimeout = 10.0,
    quiet: Quiet = False,
) -> None:
    """Run configs × solvers × sweep values, each into its own folder under OUT, one row per run in --db.

    Resumable: rerunning the same command skips the runs already recorded (whose folder still exists);
    runs of a killed or interrupted batch have no row and run again.
    """
    specs = _plan(configs, solvers, presets, sweep, set_, skip_missing)
    db = db or (out / "results.sqlite")
    store = _store(db, db_timeout)
    try:
        if dry_run:
            from rich.table import Table

            from singval.runs.batch.engine import describe_plan

            t = Table(title=f"{len(specs)} planned run(s); results {db}; folders under {out}")
            for c in ("action", "run", "folder"):
                t.add_column(c, no_wrap=c != "run")
            for d in describe_plan(specs, store, out, force=force, retry_failed=retry_failed):
                t.add_row(d["action"], d["label"], d["folder"])
            _wide_console().print(t)
            raise typer.Exit(0)
        ex = _executor(executor, workers, scheduler, connect_timeout, timeout)
        s = _run(specs, store, out, ex, force=force, retry_failed=retry_failed, quiet=quiet)
        rows = store.count()
    finally:
        store.close()
    if s.interrupted:
        _err().print(f"[bold red]interrupted[/]: {s.ran} run(s) recorded; rerun the same command to do the rest")
        raise typer.Exit(130)
    counts = ", ".join(f"{n} {k}" for k, n in sorted(s.statuses.items())) or "nothing to run"
    typer.echo(f"batch: {s.planned} planned, {s.skipped} skipped (already recorded), {s.ran} run ({counts}) in "
               f"{s.wall_time:.1f} s; {rows} row(s) in {db}; folders in {out}")
    raise typer.Exit(s.exit_code)


def compare(
    config: Annotated[Path, typer.Argument(help="YAML run config.", show_default=False)],
    solvers: Solvers = None,
    presets: Presets = None,
    set_: Sets = None,
    db: Annotated[Path | None, typer.Option("--db", help="Also keep the runs in this SQLite results file "
                                                         "(and reuse the ones it holds).")] = None,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Folder of the run folders (default "
                                                                 "runs/compare/<name>).")] = None,
    executor: Executor = "local",
    workers: Workers = None,
    scheduler: Scheduler = None,
    connect_timeout: ConnectTimeout = 10.0,
    timeout: RunTimeout = None,
    db_timeout: DbTimeout = 10.0,
    quiet: Quiet = False,
) -> None:
    """Run one config with several solvers (and tolerance presets) and print one comparison table.

    Columns: status, objective, relative objective difference to the best certified run, certified max
    distortion, bound, worst violation, flips, iterations, compile / solve / total time.
    """
    if not solvers:
        from singval.config import load_config
        from singval.errors import ConfigError

        try:  # a bad config fails before the solvers are probed (importing CVXPY and probing take seconds)
            load_config(config, overrides=set_ or [])
        except ConfigError as exc:
            _fail(str(exc))
        from singval.solvers import usable_solvers

        solvers = [",".join(usable_solvers())]
    specs = _plan([config], solvers, presets or ["default"], [], set_, False)
    out = out or Path("runs") / "compare" / specs[0].name
    tmp = None
    if db is None:
        tmp = tempfile.TemporaryDirectory(prefix="singval-compare-")
        db_path = Path(tmp.name) / "results.sqlite"
    else:
        db_path = db
    store = _store(db_path, db_timeout)
    try:
        ex = _executor(executor, workers, scheduler, connect_timeout, timeout)
        s = _run(specs, store, out, ex, quiet=quiet)
        rows = store.rows([sp.key for sp in specs])
    finally:
        store.close()
        if tmp is not None:
            tmp.cleanup()
    if s.interrupted:
        _err().print("[bold red]interrupted[/]")
        raise typer.Exit(130)
    from singval.runs.batch.compare import comparison_table

    title = f"{specs[0].name}: {len(rows)} run(s)" + (f", results in {db}" if db else "") + f", folders in {out}"
    _wide_console().print(comparison_table(rows, title=title))
    raise typer.Exit(s.exit_code)


def report(
    db: Annotated[Path, typer.Option("--db", help="SQLite results file written by singval batch.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Report folder (report.md, report.html, *.png).")] = Path(
        "report"),
    shift: Annotated[float, typer.Option("--shift", min=0.0, help="Shift (s) of the shifted geometric mean.")] = 10.0,
    title: Annotated[str | None, typer.Option("--title", help="Report title.")] = None,
    db_timeout: DbTimeout = 10.0,
) -> None:
    """Write a Markdown + HTML report of a results database: success rates, shifted geometric mean times,
    objective gaps, plots (time vs size, performance profile, distortion), links to each run's render.png."""
    from singval.runs.batch.report import write_report
    from singval.runs.batch.store import StoreError

    store = _store(db, db_timeout, readonly=True)
    try:
        rows = store.rows()
        if not rows:
            _fail(f"{db}: holds no runs yet; run singval batch ... --db {db} first")
        paths = write_report(rows, out, shift=shift, title=title, source=str(db), batches=store.batches())
    except StoreError as exc:
        _fail(str(exc))
    finally:
        store.close()
    typer.echo(f"report of {len(rows)} run(s): {paths['markdown']} and {paths['html']}")


def register(app: typer.Typer) -> None:
    """Add ``batch``, ``compare`` and ``report`` to the ``singval`` app."""
    app.command("batch")(batch)
    app.command("compare")(compare)
    app.command("report")(report)
