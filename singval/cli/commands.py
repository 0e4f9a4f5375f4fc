"""Typer commands. No maths here: configs are validated by :mod:`singval.config` and run by
:mod:`singval.runs`."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from singval.cli.describe import describe as _describe

__all__ = ["app", "main"]

app = typer.Typer(
    name="singval",
    help="Controlling singular values with semidefinite programming (Kovalsky et al. 2014).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)

SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", "-s", metavar="KEY=VALUE",
                 help="Override a config value, e.g. --set constraints.0.k=3 --set mesh.counts=[30,5,5] "
                      "(the value is read as YAML; repeatable)."),
]


def _err() -> Console:
    return Console(stderr=True, highlight=False, soft_wrap=True)


def _fail(message: str, code: int = 2) -> None:
    _err().print(f"[bold red]error:[/] {escape(message)}")
    raise typer.Exit(code)


@app.callback()
def _root(verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Debug logging on stderr.")] = False) -> None:
    """singval command line."""
    root = logging.getLogger()
    if not any(getattr(h, "_singval_cli", False) for h in root.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler._singval_cli = True  # type: ignore[attr-defined]
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
        root.addHandler(handler)
    for h in root.handlers:
        if getattr(h, "_singval_cli", False):
            # run.log gets INFO records from singval's loggers; the terminal only warnings (or debug with -v)
            h.setLevel(logging.DEBUG if verbose else logging.WARNING)
    if verbose:
        root.setLevel(logging.DEBUG)


@app.command()
def validate(
    configs: Annotated[list[Path], typer.Argument(help="YAML run config(s).", show_default=False)],
    set_: SetOption = None,
    inputs: Annotated[bool, typer.Option("--inputs", "-i", help="Also build the mesh, select the handles and "
                                                               "check the solver name (no solve).")] = False,
) -> None:
    """Check config files without running them (exit 0 when all are valid, 2 otherwise)."""
    from singval.config import load_config
    from singval.errors import ConfigError

    bad = 0
    for path in configs:
        try:
            if inputs:
                from singval.runs import prepare_inputs

                cfg, data = prepare_inputs(path, overrides=set_ or [])
            else:
                cfg, data = load_config(path, overrides=set_ or []), None
        except ConfigError as exc:
            _err().print(f"[bold red]error:[/] {escape(str(exc))}")
            bad += 1
            continue
        facts = ""
        if data is not None and hasattr(data, "V"):
            facts = (f" ({len(data.V)} vertices, {len(data.T)} elements, "
                     + ", ".join(f"{h.name}: {len(h.vertices)} vertices" for h in data.handles) + ")")
        typer.echo(f"OK {path}: app {cfg.app}, name {cfg.name}{_describe(cfg)}{facts}")
    if bad:
        raise typer.Exit(2)


@app.command()
def run(
    config: Annotated[Path, typer.Argument(help="YAML run config.", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Run folder to create (default runs/<name>).")] = None,
    solver: Annotated[str | None, typer.Option("--solver", help="Solver backend, e.g. CLARABEL or SCS "
                                                                "(overrides solver.name).")] = None,
    set_: SetOption = None,
    force: Annotated[bool, typer.Option("--force", "-f", help="Replace an existing run folder at --out.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
) -> None:
    """Run a config into a folder: result.json, mesh.vtu, convergence.png, distortion_hist.png, render.png, run.log.

    Exit code 0 certified, 3 a bound is violated, 1 infeasible / solver failure, 2 bad input or an output folder
    that cannot be written, 130 interrupted (Ctrl-C, SIGTERM).
    """
    from singval.errors import OutputError
    from singval.runs import run_config
    from singval.runs.signals import stop_on_signals

    try:
        with stop_on_signals():  # kill PID (SIGTERM) unwinds like Ctrl-C
            outcome = run_config(config, out=out, solver=solver, overrides=set_ or [], force=force, console=_err(),
                                 quiet=quiet)
    except KeyboardInterrupt:
        _err().print("[bold red]interrupted[/]: no partial output folder was left behind")
        raise typer.Exit(130) from None
    except OutputError as exc:
        _fail(str(exc))
    if outcome.out_dir is None:
        _fail(outcome.message, outcome.exit_code)
    typer.echo(f"{outcome.status}: outputs in {outcome.out_dir}")
    raise typer.Exit(outcome.exit_code)


def _register_batch_commands() -> None:
    from singval.cli.batch_commands import register  # batch, compare, report

    register(app)
    from singval.cli.package_commands import register as register_package  # schema, examples

    register_package(app)
    from singval.cli.view_command import register as register_view  # view (trame, optional extra)

    register_view(app)


_register_batch_commands()


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the exit code."""
    try:
        app(args=argv, prog_name="singval", standalone_mode=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0
