"""Serving the viewer on localhost: ``singval view PATH``.

The server binds 127.0.0.1 only, prints one line ``singval view: serving http://127.0.0.1:PORT/`` when
it is ready (tests wait on that line), and runs until interrupted (SIGINT/SIGTERM).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from singval.view.database import is_database
from singval.view.errors import ViewError

__all__ = ["HOST", "URL_PREFIX", "build_app", "require_view_packages", "resolve", "serve"]

HOST = "127.0.0.1"
URL_PREFIX = "singval view: serving "


def require_view_packages() -> None:
    """Raise :class:`ViewError` with the install command when trame is missing."""
    missing = []
    for mod in ("trame", "trame_vtk", "trame_vuetify"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod.replace("_", "-"))
    if missing:
        raise ViewError(f"the viewer needs {', '.join(missing)}: pip install 'singval[view]' "
                        "(trame, trame-vtk, trame-vuetify, trame-pyvista).")


def resolve(path: str | Path) -> tuple[Path, bool]:
    """``(path, is_database)`` for a run folder, a results database, or a batch output folder (its
    ``results.sqlite``).

    Raises
    ------
    ViewError
        Neither a run folder nor a results database.
    """
    p = Path(path)
    if not p.exists():
        raise ViewError(f"{p}: no such file or folder; pass a run folder (from `singval run`) or a "
                        "results.sqlite (from `singval batch`).")
    if p.is_dir() and not (p / "result.json").exists() and is_database(p / "results.sqlite"):
        return p / "results.sqlite", True
    if p.is_file():
        if not is_database(p):
            raise ViewError(f"{p}: not a SQLite results database; pass a run folder or the results.sqlite "
                            "written by `singval batch`.")
        return p, True
    if not (p / "result.json").exists():
        raise ViewError(f"{p}: no result.json in this folder; pass a run folder (from `singval run`) or a "
                        "results.sqlite (from `singval batch`).")
    return p, False


def build_app(path: str | Path):
    """The :class:`~singval.view.page.ViewerApp` of ``path`` (run folder or results database)."""
    require_view_packages()
    from singval.view.page import ViewerApp

    p, db = resolve(path)
    return ViewerApp(p, database=db)


@contextlib.contextmanager
def _own_argv() -> Iterator[None]:
    """trame parses ``sys.argv`` when it starts; hide singval's own arguments from it."""
    saved = sys.argv
    sys.argv = saved[:1]
    try:
        yield
    finally:
        sys.argv = saved


def serve(path: str | Path, *, port: int = 0, open_browser: bool = True,
          on_ready: Callable[[str], None] | None = None) -> None:
    """Serve the page of ``path`` on ``http://127.0.0.1:PORT/`` until interrupted.

    Parameters
    ----------
    path : path
        Run folder or results database.
    port : int
        0 picks a free port.
    open_browser : bool
        Open the system's browser on the page.
    on_ready : callable, optional
        Called with the URL once the server listens (default: print :data:`URL_PREFIX` + URL).
    """
    app = build_app(path)
    server = app.server

    def ready(**_: object) -> None:
        url = f"http://{HOST}:{server.port}/"
        if on_ready is None:
            print(URL_PREFIX + url, flush=True)
        else:
            on_ready(url)
        if open_browser:
            import webbrowser

            webbrowser.open(url)

    server.controller.on_server_ready.add(ready)
    with _own_argv():
        server.start(port=port, host=HOST, open_browser=False, show_connection_info=False, timeout=0,
                     disable_logging=True)
