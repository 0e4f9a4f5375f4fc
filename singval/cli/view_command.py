"""``singval view PATH``: a run folder or a results database in the browser (``pip install 'singval[view]'``).

No maths here: reading and drawing live in :mod:`singval.view`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

__all__ = ["register", "view"]


def view(
    path: Annotated[Path, typer.Argument(help="Run folder (from `singval run`) or results.sqlite (from `singval "
                                              "batch`, or its output folder).", show_default=False)],
    port: Annotated[int, typer.Option("--port", "-p", min=0, max=65535, help="Port on 127.0.0.1 (0: a free one).")]
    = 0,
    no_browser: Annotated[bool, typer.Option("--no-browser", help="Print the URL only; do not open a browser.")]
    = False,
    export: Annotated[Path | None, typer.Option("--export", metavar="FILE.html", help="Write the run's scene as one "
                                                "self-contained offline HTML file instead of serving it.")] = None,
    field: Annotated[str | None, typer.Option("--field", help="Cell field of the exported scene (default: the "
                                                             "run's first, usually distortion).")] = None,
) -> None:
    """Look at a run or a batch in the browser: the mesh coloured by a field, the bound, convergence, facts.

    Serves on http://127.0.0.1:PORT/ until Ctrl-C; with --export writes an offline HTML file and exits.
    """
    from singval.view.errors import ViewError

    err = Console(stderr=True, highlight=False, soft_wrap=True)
    try:
        if export is not None:
            from singval.view.export import export_html

            out = export_html(path, export, field=field)
            typer.echo(f"scene written to {out}")
            return
        from singval.view.server import serve

        serve(path, port=port, open_browser=not no_browser)
    except ViewError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}")
        raise typer.Exit(2) from None
    except OSError as exc:  # the port is taken, the export target cannot be written
        err.print(f"[bold red]error:[/] {escape(str(exc))}")
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        raise typer.Exit(130) from None


def register(app: typer.Typer) -> None:
    """Add ``view`` to the ``singval`` command group."""
    app.command(name="view")(view)
