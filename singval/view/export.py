"""``singval view PATH --export scene.html``: the run's scene as one self-contained offline HTML file.

The 3-D part is trame-vtk's static vtk.js viewer (the library and the scene are inlined in the file,
nothing is fetched); a side panel adds the run's facts, the colour bar with the bound marked, and the
run's pictures as inline PNGs.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

from singval.atomic import atomic_target
from singval.view.runfolder import RunView, load_run, run_facts
from singval.view.scene import SceneOptions, draw, gradient_css, quiet_vtk, surfaces
from singval.view.server import require_view_packages, resolve

from .errors import ViewError

__all__ = ["export_html", "scene_plotter"]

_PANEL_CSS = ("position: fixed; top: 0; right: 0; width: 340px; height: 100%; overflow-y: auto; background: "
              "rgba(255,255,255,0.93); font: 13px sans-serif; padding: 8px; box-sizing: border-box; z-index: 10;")


def scene_plotter(run: RunView, opts: SceneOptions, *, window_size: tuple[int, int] = (1000, 700)):
    """An off-screen pyvista plotter holding the scene of ``run``; returns ``(plotter, shown)`` (see
    :func:`singval.view.scene.draw`)."""
    import pyvista as pv

    quiet_vtk()
    if run.mesh is None and run.sequence is None:
        raise ViewError(f"{run.path}: this run has no mesh (app {run.app}); its pictures are "
                        f"{', '.join(str(p.name) for p in run.pictures.values()) or 'none'}.")
    pl = pv.Plotter(off_screen=True, window_size=window_size)
    pl.set_background("white")
    shown = draw(pl, run, surfaces(run), opts)
    pl.reset_camera()
    return pl, shown


_FAVICONS = "https://kitware.github.io/vtk-js/icon/favicon-"


def _panel_script(panel: str) -> str:
    """A script adding ``panel`` to the body, again whenever the viewer empties the body (it does on load)."""
    text = json.dumps(panel).replace("</", "<\\/")
    return ("<script>(function () {\n"
            f"  const html = {text};\n"
            "  function add() {\n"
            "    if (document.getElementById('singval-panel')) return;\n"
            "    const d = document.createElement('div');\n"
            "    d.innerHTML = html; document.body.appendChild(d.firstChild);\n"
            "  }\n"
            "  new MutationObserver(add).observe(document.body, {childList: true});\n"
            "  window.addEventListener('load', add); add();\n"
            "})();</script>\n")


def _panel(run: RunView, shown: dict) -> str:
    lo, hi = shown["clim"]
    b = shown["bound"]
    rows = "".join(f"<tr><td style='color:#666;padding-right:8px'>{html.escape(a)}</td><td>{html.escape(t)}</td></tr>"
                   for a, t in run_facts(run.result))
    mark = ""
    if b is not None and hi > lo:
        pct = 100.0 * (b - lo) / (hi - lo)
        mark = (f"<div style='position:absolute;left:22px;bottom:calc({pct:.2f}% - 8px);color:#c00;font-weight:bold;"
                f"border-bottom:2px solid #c00;white-space:nowrap'>bound {b:.4g}</div>")
    bar = (f"<div style='margin:24px 0 24px 8px;position:relative;height:220px;width:18px;border:1px solid #888;"
           f"background:{gradient_css()}'><div style='position:absolute;top:-18px;left:0'>{hi:.4g}</div>"
           f"<div style='position:absolute;bottom:-18px;left:0'>{lo:.4g}</div>{mark}</div>")
    pics = "".join(
        f"<div style='margin-top:8px'><div style='color:#666'>{html.escape(c)}</div><img style='width:100%' "
        f"src='data:image/png;base64,{base64.b64encode(p.read_bytes()).decode('ascii')}'></div>"
        for c, p in run.pictures.items())
    title = html.escape(f"{run.name} ({run.app}): colour {shown['field']}")
    return (f"<div id='singval-panel' style='{_PANEL_CSS}'><b>{title}</b><table>{rows}</table>{bar}{pics}</div>")


def export_html(path: str | Path, out: str | Path, *, field: str | None = None, show: str = "deformed") -> Path:
    """Write the scene of the run folder ``path`` to ``out`` (one HTML file, works offline).

    Parameters
    ----------
    path : path
        Run folder.
    out : path
        HTML file to write.
    field : str, optional
        Cell field to colour by (default: the run's first).
    show : str
        ``deformed``, ``rest`` or ``both``.

    Returns
    -------
    Path
    """
    require_view_packages()
    p, db = resolve(path)
    if db:
        raise ViewError(f"{p}: --export takes a run folder; a results database is a table (open one of its runs' "
                        "folders, or `singval report` for a static report of a batch).")
    run = load_run(p)
    if field is not None and field not in run.fields:
        raise ViewError(f"--field {field!r}: the run has the cell fields {', '.join(run.fields) or 'none'}.")
    pl, shown = scene_plotter(run, SceneOptions(field=field, show=show))
    try:
        page = pl.trame.export_html(None).read()
    finally:
        pl.close()
    page = page.replace("<title>", "<title>singval: ", 1)
    # the viewer sets favicons from its project's web site: keep the file from reaching the network
    page = page.replace(_FAVICONS, "data:,")
    i = page.rfind("</body>")
    if i < 0:
        raise ViewError("trame-vtk's static viewer changed (no </body>); cannot add the facts panel.")
    page = page[:i] + _panel_script(_panel(run, shown)) + page[i:]
    out = Path(out)
    with atomic_target(out, suffix=".tmp") as tmp:
        Path(tmp).write_text(page, encoding="utf-8")
    return out
