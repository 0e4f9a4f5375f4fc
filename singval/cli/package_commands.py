"""``singval schema`` and ``singval examples``: what ships with the package.

The example configs are the repository's ``configs/*.yaml`` with ``configs/run.schema.json``; the
package reaches them as ``singval/data/examples`` (a link to ``configs`` in a checkout, real files in a
wheel), so they exist once in the repository.
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

__all__ = ["example_configs", "examples", "examples_dir", "register", "schema"]


def _fail(message: str, code: int = 2) -> None:
    Console(stderr=True, highlight=False, soft_wrap=True).print(f"[bold red]error:[/] {escape(message)}")
    raise typer.Exit(code)


def examples_dir() -> Path:
    """The folder of the shipped example configs (``singval/data/examples``).

    Returns
    -------
    pathlib.Path
        A folder holding ``*.yaml`` and ``run.schema.json``.
    """
    return Path(str(resources.files("singval") / "data" / "examples"))


def example_configs() -> list[Path]:
    """The shipped example configs, sorted by name.

    Returns
    -------
    list[pathlib.Path]
        Paths of the ``*.yaml`` files in :func:`examples_dir`.
    """
    return sorted(examples_dir().glob("*.yaml"))


def _summary(path: Path) -> tuple[str, str]:
    """``(app, what it sets up)`` of an example config: mesh, handles, energy, constraints when it has them,
    else its first comment line."""
    from singval.cli.describe import describe as _describe
    from singval.config import load_config
    from singval.errors import ConfigError

    about = next((line.lstrip("# ").strip() for line in path.read_text(encoding="utf-8").splitlines()
                  if line.startswith("#") and "yaml-language-server" not in line), "")
    try:
        cfg = load_config(path)
    except ConfigError as exc:
        return "?", f"invalid: {exc}"
    return cfg.app, _describe(cfg).removeprefix(", ") or about


def schema(
    app_name: Annotated[str | None, typer.Argument(metavar="[APP]", help="One application (e.g. deformation); "
                                                   "default: the union of all.", show_default=False)] = None,
) -> None:
    """Print the JSON Schema of the run configs (from the pydantic models) on stdout."""
    from singval.config.schema import schema_text
    from singval.errors import ConfigError

    try:
        text = schema_text(app_name)
    except ConfigError as exc:
        _fail(str(exc))
    typer.echo(text, nl=False)


def examples(
    copy: Annotated[Path | None, typer.Option("--copy", metavar="DIR", help="Copy every example config (and "
                                              "run.schema.json) into DIR, created if missing.")] = None,
    force: Annotated[bool, typer.Option("--force", "-f", help="With --copy: overwrite files already in DIR.")] = False,
) -> None:
    """List the example configs shipped with singval, or copy them into a folder to run and edit."""
    from singval.config.schema import SCHEMA_FILE_NAME

    configs = example_configs()
    if not configs:
        _fail(f"no example configs found in {examples_dir()} (a broken installation: reinstall singval)", 1)
    if copy is None:
        width = max(len(p.stem) for p in configs)
        for p in configs:
            app, about = _summary(p)
            typer.echo(f"{p.stem:<{width}}  {app:<18} {about}")
        typer.echo(f"\n{len(configs)} configs in {examples_dir()}; copy them with: singval examples --copy DIR")
        return
    files = [*configs, examples_dir() / SCHEMA_FILE_NAME]
    if copy.exists() and not copy.is_dir():
        _fail(f"--copy {copy}: not a folder; give a folder to copy the configs into")
    clash = [copy / p.name for p in files if (copy / p.name).exists()]
    if clash and not force:
        _fail(f"--copy {copy}: {len(clash)} file(s) already exist (e.g. {clash[0]}); use --force to overwrite them")
    copy.mkdir(parents=True, exist_ok=True)
    for p in files:
        shutil.copyfile(p, copy / p.name)
    typer.echo(f"copied {len(configs)} configs and {SCHEMA_FILE_NAME} to {copy}; "
               f"run one with: singval run {copy / configs[0].name}")


def register(app: typer.Typer) -> None:
    """Add ``schema`` and ``examples`` to the ``singval`` app."""
    app.command("schema")(schema)
    app.command("examples")(examples)
