"""Run one config into one output folder: ``run_config(path) -> RunOutcome``.

Exit codes (also the CLI's): 0 certified, 3 a bound is violated, 1 infeasible or solver failure,
2 bad input (config, mesh, handles, solver name, existing folder). Bad input writes nothing; every
other outcome writes a complete folder (staged, then renamed into place).
"""

from __future__ import annotations

import logging
import os
import platform
import time
import traceback
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console

from singval import interrupts
from singval.config import config_dict, key_lines, load_config
from singval.errors import ConfigError, InfeasibleError, SingvalError, SolverError
from singval.names import RunStatus
from singval.runs.folder import DISK_ERRNOS, StagedFolder, check_destination, discard_own_staging, output_error
from singval.runs.progress import Reporter

if TYPE_CHECKING:  # the models load with the first config (singval.config is lazy about them)
    from singval.config import RunConfigBase

__all__ = [
    "BOUND_VIOLATED",
    "CERTIFIED",
    "EXIT_CODES",
    "INFEASIBLE",
    "INVALID",
    "SOLVER_ERROR",
    "RunOutcome",
    "default_out_dir",
    "run_config",
]

log = logging.getLogger(__name__)

CERTIFIED = RunStatus.CERTIFIED
BOUND_VIOLATED = RunStatus.BOUND_VIOLATED
INFEASIBLE = RunStatus.INFEASIBLE
SOLVER_ERROR = RunStatus.SOLVER_ERROR
#: Bad input: nothing was run or written.
INVALID = RunStatus.INVALID
EXIT_CODES = {CERTIFIED: 0, BOUND_VIOLATED: 3, INFEASIBLE: 1, SOLVER_ERROR: 1, INVALID: 2}


@dataclass(frozen=True)
class RunOutcome:
    """What a run ended with.

    Attributes
    ----------
    status : str
        ``certified``, ``bound_violated``, ``infeasible``, ``solver_error`` or ``invalid`` (bad input).
    exit_code : int
        0, 3, 1, 1, 2 respectively.
    out_dir : Path or None
        The run folder (None when nothing was written).
    message : str
        One line for the user.
    name : str or None
        The run's name.
    summary : dict
        The main facts of ``result.json`` (empty for bad input).
    """

    status: str
    exit_code: int
    out_dir: Path | None
    message: str
    name: str | None = None
    summary: dict | None = None

    @property
    def ok(self) -> bool:
        """Certified."""
        return self.exit_code == 0


# The app runners (singval.runs.apps) and the output writers (singval.runs.outputs) import the maths (CVXPY,
# numpy: ~1 s); they are imported on first use, after the config is validated, so bad input answers at once.
def get_runner(app: str) -> Any:
    """The runner of ``app`` (:func:`singval.runs.apps.get_runner`)."""
    from singval.runs.apps import get_runner as _get_runner

    return _get_runner(app)


def write_json(path: Path, data: dict[str, Any]) -> None:
    """:func:`singval.runs.outputs.write_json`."""
    from singval.runs.outputs import write_json as _write_json

    _write_json(path, data)


def write_failure_outputs(rows: list[dict[str, Any]], cfg: RunConfigBase, folder: Path, status: str) -> dict[str, Any]:
    """:func:`singval.runs.outputs.write_failure_outputs`."""
    from singval.runs.outputs import write_failure_outputs as _write_failure_outputs

    return _write_failure_outputs(rows, cfg, folder, status)


def default_out_dir(cfg: RunConfigBase) -> Path:
    """``runs/<name>`` under the working directory."""
    return Path("runs") / (cfg.name or cfg.app)


def _invalid(message: str, name: str | None = None) -> RunOutcome:
    return RunOutcome(status=INVALID, exit_code=EXIT_CODES[INVALID], out_dir=None, message=message, name=name)


def _solver_check(cfg: RunConfigBase, source: str, lines: dict) -> None:
    if cfg.solver.name is None:
        return
    from singval.solvers.registry import get_backend

    try:
        get_backend(cfg.solver.name)
    except SolverError as exc:
        line = lines.get(("solver", "name"), lines.get(("solver",)))
        where = f"{source}:{line}" if line else source
        raise ConfigError(f"{where}: solver.name: {exc}") from None


def _solver_info(name: str | None) -> dict:
    """Name and version of a solver known by name (version None when unknown)."""
    version = None
    if name:
        from singval.solvers.registry import solver_version

        try:
            version = solver_version(name)
        except SingvalError as exc:
            log.debug("no version for solver %s: %s", name, exc)
    return {"name": name, "version": version}


def prepare_inputs(config: str | Path, overrides: Iterable[str] = ()) -> tuple[RunConfigBase, Any]:
    """Validate a config and build its inputs (mesh, handles) without running anything.

    Returns
    -------
    (config model, inputs)

    Raises
    ------
    ConfigError
        Naming file, line and key.
    """
    cfg = load_config(config, overrides=overrides)
    lines = key_lines(config)
    runner = get_runner(cfg.app)
    if runner.check is not None:
        runner.check(cfg, str(config), lines)
    _solver_check(cfg, str(config), lines)
    return cfg, runner.prepare(cfg, source=str(config), lines=lines)


def _versions() -> dict:
    import numpy

    import singval

    out = {"singval": singval.__version__, "python": platform.python_version(), "numpy": numpy.__version__}
    try:
        out["cvxpy"] = metadata.version("cvxpy")  # the version only: runs do not import the maths
    except metadata.PackageNotFoundError as exc:
        log.debug("cvxpy version unknown: %s", exc)
    return out


def run_config(
    config: str | Path | RunConfigBase,
    *,
    out: str | Path | None = None,
    solver: str | None = None,
    overrides: Iterable[str] = (),
    force: bool = False,
    console: Console | None = None,
    quiet: bool = False,
) -> RunOutcome:
    """Run one config and write its output folder.

    Parameters
    ----------
    config : path or config model
        A YAML file (validated with :func:`singval.config.load_config`) or an already validated model.
    out : path, optional
        The run folder to create; default ``runs/<name>``.
    solver : str, optional
        Overrides ``solver.name``.
    overrides : iterable of str
        ``dotted.key=value`` settings (only with a path ``config``).
    force : bool
        Replace an existing run folder at ``out`` (once the new one is complete).
    console : rich Console, optional
        Where progress goes (default stderr).
    quiet : bool
        No progress output (``run.log`` is still written).

    Returns
    -------
    RunOutcome
        Bad input gives ``status="invalid"``, ``exit_code=2`` and writes nothing.

    Notes
    -----
    Exceptions other than singval's (bugs, ``KeyboardInterrupt``) propagate, after the staging
    folder is removed: no partial folder is ever left behind. So does
    :class:`~singval.errors.OutputError` (the folder cannot be written: full or read-only file system).
    """
    overrides = list(overrides)
    if solver is not None:
        overrides.append(f"solver.name={solver}")
    loaded = _load(config, overrides)
    if isinstance(loaded, RunOutcome):
        return loaded
    cfg, source, lines = loaded
    name = cfg.name or cfg.app
    try:
        runner = get_runner(cfg.app)
        if runner.check is not None:
            runner.check(cfg, source, lines)
        _solver_check(cfg, source, lines)
        out_dir = Path(out) if out is not None else default_out_dir(cfg)
        check_destination(out_dir, force)
        inputs = runner.prepare(cfg, source=source, lines=lines)
    except ConfigError as exc:
        return _invalid(str(exc), name)

    try:
        stage = StagedFolder(out_dir)
    except KeyboardInterrupt:  # landed after the folder was made, before it was handed over
        discard_own_staging(out_dir)
        raise
    reporter: Reporter | None = None
    committed = False
    try:
        reporter = Reporter(stage.path / "run.log", console=console, quiet=quiet)
        started = time.time()
        reporter.say(f"singval run {name} ({cfg.app}) -> {out_dir}")
        if overrides:
            reporter.say("overrides: " + ", ".join(overrides))
        t0 = time.perf_counter()
        with reporter.capture_warnings():
            result, status, error, extra_err = _run_app(runner, cfg, inputs, reporter, source)
        wall = time.perf_counter() - t0
        base: dict[str, Any] = {
            "name": name,
            "app": cfg.app,
            "config_file": str(Path(config).resolve()) if isinstance(config, str | os.PathLike) else None,
            "overrides": overrides,
            "config": config_dict(cfg),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(started)),
            "versions": _versions(),
            "host": {"machine": platform.machine(), "system": platform.system(), "node": platform.node()},
        }
        fields, status, message = _outputs(runner, result, (status, error, extra_err), cfg, inputs, stage.path,
                                           reporter.rows)
        record = {**base, "status": status, "exit_code": EXIT_CODES[status], "message": message, **fields}
        record["totals"] = {**record.get("totals", {}), "wall_time": wall}
        record["warnings"] = list(reporter.warnings)
        style = {CERTIFIED: "bold green", BOUND_VIOLATED: "bold red"}.get(status, "bold red")
        reporter.say(message, style=style)
        reporter.close()
        reporter = None
        write_json(stage.path / "result.json", record)
        interrupts.checkpoint()  # a Ctrl-C lost on the way (in a finaliser) stops the run before it publishes
        final = stage.commit(force)
        committed = True
    except _BadInput as exc:
        return _invalid(str(exc), name)
    except OSError as exc:  # full or read-only file system: the staging folder goes, earlier results stay
        if exc.errno in DISK_ERRNOS:
            raise output_error(out_dir, exc) from None
        raise
    except BaseException:
        log.debug("run %s aborted:\n%s", name, traceback.format_exc())
        raise
    finally:
        _close(reporter, None if committed else stage)
    summary = {k: record.get(k) for k in ("status", "objective", "iterations", "certificate", "solver", "totals")}
    return RunOutcome(status=status, exit_code=EXIT_CODES[status], out_dir=final, message=message, name=name,
                      summary=summary)


def _close(reporter: Reporter | None, unfinished: StagedFolder | None) -> None:
    """Close the run's log and discard its staging folder unless it was committed (``unfinished`` None)."""
    if reporter is not None:
        reporter.close()
    if unfinished is not None:
        unfinished.discard()


class _BadInput(Exception):
    """Bad input found while the app ran (before any result): nothing is written."""


def _load(config: str | Path | RunConfigBase,
          overrides: list[str]) -> tuple[RunConfigBase, str, dict[Any, int]] | RunOutcome:
    """The validated config with the overrides, its source name and key lines; or the invalid outcome."""
    if not isinstance(config, str | os.PathLike):  # an already validated model
        if overrides:
            import yaml

            from singval.config import parse_config

            try:
                config = parse_config(yaml.safe_dump(config_dict(config)), source=f"<{config.name or config.app}>",
                                      overrides=overrides)
            except ConfigError as exc:
                return _invalid(str(exc), config.name)
        return config, f"<{config.name or config.app}>", {}
    try:
        cfg = load_config(config, overrides=overrides)
    except ConfigError as exc:
        return _invalid(str(exc))
    return cfg, str(config), key_lines(config)


def _outputs(runner: Any, result: Any, failure: tuple[RunStatus | None, str | None, dict[str, Any]],
             cfg: RunConfigBase, inputs: Any, folder: Path,
             rows: list[dict[str, Any]]) -> tuple[dict[str, Any], Any, str]:
    """The app's outputs written into ``folder`` (or the failure's, ``failure`` from :func:`_run_app`): the
    record's fields, the status, the message."""
    if result is not None:
        fields = runner.write(result, cfg, inputs, folder)
        status = fields.pop("status")
        return fields, status, _success_message(status, fields)
    status, error, extra_err = failure
    assert status is not None  # set by the except branch that caught the failure
    fields = write_failure_outputs(rows, cfg, folder, status)
    fields["error"] = {"type": status, "message": error, **extra_err}
    fields["solver"] = _solver_info(cfg.solver.name or extra_err.get("solver"))
    return fields, status, f"{status}: {error}"


def _run_app(runner: Any, cfg: RunConfigBase, inputs: Any, reporter: Reporter,
             source: str) -> tuple[Any, RunStatus | None, str | None, dict[str, Any]]:
    """The app's run: ``(result, None, None, {})``, or ``(None, status, message, error fields)`` when the
    solve failed (infeasible, solver error); bad input found by the app raises :class:`_BadInput`."""
    try:
        result = runner.run(cfg, inputs, reporter)
    except InfeasibleError as exc:
        return None, INFEASIBLE, str(exc), {"phase1_slack": exc.slack}
    except SolverError as exc:
        return None, SOLVER_ERROR, str(exc), {"solver": exc.solver, "solver_status": exc.status}
    except ConfigError as exc:
        raise _BadInput(str(exc)) from None
    except SingvalError as exc:
        raise _BadInput(f"{source}: {type(exc).__name__}: {exc}") from None
    if result is None:
        raise RuntimeError(f"the {cfg.app} runner returned no result and raised nothing (a singval bug)")
    return result, None, None, {}


def _success_message(status: str, fields: dict) -> str:
    c = fields.get("certificate") or {}
    notes = "; " + "; ".join(fields["notes"]) if fields.get("notes") else ""
    if fields.get("headline"):  # apps without a mesh state their own facts
        if status == CERTIFIED:
            return f"certified: {fields['headline']}"
        return f"BOUND VIOLATED: {fields['headline']}{notes}"
    facts = (f"max distortion {c.get('max_distortion', float('nan')):.7g}, flips {c.get('flips')}, "
             f"σ in [{c.get('min_sigma_min', float('nan')):.4g}, {c.get('max_sigma_max', float('nan')):.4g}], "
             f"{fields.get('iterations')} iterations")
    if status == CERTIFIED:
        if not fields.get("bounded", True):
            return f"done, no bound requested (nothing to certify): {facts}"
        return f"certified: {facts}"
    worst = c.get("worst_violation")
    worst_text = "n/a" if worst is None else f"{worst:.3g}"  # a certificate without it: say so, do not crash
    return f"BOUND VIOLATED: {facts}; worst violation {worst_text} (rtol {c.get('rtol')}){notes}"
