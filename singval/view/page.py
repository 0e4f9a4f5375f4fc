"""The web page of ``singval view`` (trame + vuetify 3, rendering in the browser with vtk.js).

Two pages in one app: the run page (scene, field list, rest/deformed, colour bar with the bound
marked, ICP step slider and target, the run's facts and pictures) and, for a results database, the
table of runs (sortable, searchable; a click on a row opens that run's page).
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

from singval.view.database import HEADERS, load_table
from singval.view.runfolder import RunView, load_run, run_facts
from singval.view.scene import SHOW_MODES, SceneOptions, Surfaces, draw, gradient_css, quiet_vtk, surfaces

__all__ = ["ViewerApp"]

_NUMERIC = ("objective", "max_distortion", "time")
_HEIGHT = "calc(100vh - 64px)"  # below the toolbar
_COLOURBAR = ("position: absolute; right: 16px; top: 40px; bottom: 40px; width: 18px; border: 1px solid #888; "
              "z-index: 2;")


def _png_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _fmt(x: float) -> str:
    return f"{x:.4g}"


class ViewerApp:
    """A trame server showing a run folder or a results database.

    Parameters
    ----------
    path : Path
        Run folder or ``results.sqlite``.
    database : bool
        ``path`` is a results database.
    server : trame server, optional
        Default: a new one (``trame.app.get_server``) named after the path.
    """

    def __init__(self, path: Path, *, database: bool, server: Any = None) -> None:
        import pyvista as pv
        from trame.app import get_server

        quiet_vtk()
        self.path = Path(path)
        self.database = database
        self.server = server or get_server(f"singval-view-{id(self)}", client_type="vue3")
        self.state, self.ctrl = self.server.state, self.server.controller
        self.plotter = pv.Plotter(off_screen=True, window_size=(900, 700))
        self.plotter.set_background("white")
        self.run: RunView | None = None
        self.surf = Surfaces()
        self.view: Any = None
        self._pending_reset = False
        self._init_state()
        if database:
            self.state.rows = load_table(self.path)
        else:
            self.open_run(self.path)
        self._layout()
        self.state.change("field", "step", "target", "edges")(self._redraw)
        self.state.change("show")(self._reframe)

    # ------------------------------------------------------------------ state

    def _init_state(self) -> None:
        s = self.state
        s.page = "db" if self.database else "run"
        s.database = self.database
        s.headers = [{"title": t, "key": k, "sortable": True} for k, t in HEADERS]
        s.rows = []
        s.search = ""
        s.fields, s.field = [], None
        s.show_modes, s.show = list(SHOW_MODES), "deformed"
        s.n_steps, s.step, s.step_labels = 0, 0, []
        s.has_target, s.target, s.edges = False, True, False
        s.facts, s.pictures, s.notes = [], [], []
        s.title = ""
        s.gradient = gradient_css()
        s.clim_lo, s.clim_hi, s.bound, s.bound_pct = "", "", None, 0.0
        s.rendered = 0  # bumped after every scene update (tests wait on it)
        s.error = ""

    def open_run(self, folder: Path) -> None:
        """Load a run folder into the scene and the facts panel."""
        run = load_run(folder)
        self.run, self.surf = run, surfaces(run)
        s = self.state
        s.title = f"{run.name} ({run.app})"
        s.fields = list(run.fields)
        if s.field not in run.fields:
            s.field = run.fields[0] if run.fields else None
        s.show = "deformed"
        s.n_steps = 0 if run.sequence is None else len(run.sequence)
        s.step = max(0, s.n_steps - 1)
        s.step_labels = run.sequence_labels
        s.has_target = run.target is not None
        s.facts = [{"label": a, "text": b} for a, b in run_facts(run.result)]
        s.notes = [str(n) for n in run.result.get("notes") or []]
        s.pictures = [{"caption": c, "src": _png_uri(p)} for c, p in run.pictures.items()]
        self._draw(reset_camera=True)

    def _draw(self, reset_camera: bool = False) -> None:
        run, s = self.run, self.state
        if run is None:
            return
        opts = SceneOptions(field=s.field, show=s.show, step=int(s.step) if s.n_steps else None,
                            target=bool(s.target), edges=bool(s.edges))
        shown = draw(self.plotter, run, self.surf, opts)
        lo, hi = shown["clim"]
        s.clim_lo, s.clim_hi = _fmt(lo), _fmt(hi)
        b = shown["bound"]
        s.bound = None if b is None else _fmt(b)
        s.bound_pct = 0.0 if b is None or hi <= lo else 100.0 * (b - lo) / (hi - lo)
        if reset_camera:
            self.plotter.reset_camera()
        self._pending_reset = reset_camera
        if self.view is not None:
            self.view.update()
        s.rendered += 1

    def _scene_loaded(self, *args: Any, **kwargs: Any) -> None:
        """The browser has the new scene: frame it when the mesh moved (new run, rest beside)."""
        if self._pending_reset and self.view is not None:
            self._pending_reset = False
            self.view.reset_camera()

    def _redraw(self, **changes: Any) -> None:
        self._draw(reset_camera=False)

    def _reframe(self, **changes: Any) -> None:
        self._draw(reset_camera=True)

    def _open_row(self, run_key: str) -> None:
        row = next((r for r in self.state.rows if r["run_key"] == run_key), None)
        if row is None or not row.get("folder"):
            self.state.error = f"run {run_key}: its folder is gone (no result.json); nothing to show"
            return
        self.state.error = ""
        self.open_run(Path(row["folder"]))
        self.state.page = "run"

    # ------------------------------------------------------------------ layout

    def _toolbar(self, v3: Any) -> None:
        v3.VBtn("runs", prepend_icon="mdi-arrow-left", v_show="database && page == 'run'", classes="sv-back",
                click="page = 'db'")
        v3.VSelect(v_model=("field",), items=("fields",), label="colour by", density="compact", hide_details=True,
                   v_show="page == 'run' && fields.length", classes="sv-field mx-2", style="max-width: 230px")
        v3.VSelect(v_model=("show",), items=("show_modes",), label="mesh", density="compact", hide_details=True,
                   v_show="page == 'run' && fields.length", classes="sv-show mx-2", style="max-width: 150px")
        v3.VCheckbox(v_model=("target",), label="target", density="compact", hide_details=True,
                     v_show="page == 'run' && has_target", classes="sv-target")
        v3.VCheckbox(v_model=("edges",), label="edges", density="compact", hide_details=True,
                     v_show="page == 'run' && fields.length", classes="sv-edges")

    def _table(self, v3: Any, html: Any) -> None:
        with v3.VCard(v_show="page == 'db'", classes="ma-2 sv-db", style="width: 100%; align-self: flex-start;"):
            v3.VCardTitle(f"runs in {self.path}")
            v3.VTextField(v_model=("search",), label="filter", prepend_inner_icon="mdi-magnify", density="compact",
                          hide_details=True, classes="mx-4 sv-search", clearable=True)
            html.Div("{{ error }}", v_show="error", classes="text-red mx-4")
            with v3.VDataTable(headers=("headers",), items=("rows",), search=("search",), items_per_page=50,
                               density="compact", hover=True, classes="sv-table", style="cursor: pointer;",
                               raw_attrs=['@click:row="(e, r) => trigger(\'sv_open_row\', [r.item.run_key])"']):
                for key in _NUMERIC:
                    with v3.Template(raw_attrs=[f'v-slot:item.{key}="{{ value }}"']):
                        html.Span("{{ value == null ? '' : Number(value.toPrecision(6)) }}")
        self.ctrl.trigger("sv_open_row")(self._open_row)

    @staticmethod
    def _colourbar(html: Any) -> None:
        with html.Div(style=("`" + _COLOURBAR + " background: ${gradient};`",), classes="sv-colourbar"):
            html.Div("{{ clim_hi }}", classes="sv-clim-hi", style="position: absolute; top: -20px; right: 0; "
                     "font-size: 12px;")
            html.Div("{{ clim_lo }}", classes="sv-clim-lo", style="position: absolute; bottom: -20px; right: 0; "
                     "font-size: 12px;")
            html.Div("bound {{ bound }}", v_show="bound !== null", classes="sv-bound",
                     style=("`position: absolute; right: 22px; bottom: calc(${bound_pct}% - 8px); white-space: "
                            "nowrap; font-size: 12px; color: #c00; font-weight: bold; border-bottom: 2px solid "
                            "#c00;`",))

    def _scene(self, v3: Any, html: Any, vtk: Any) -> None:
        with v3.VRow(v_if="page == 'run'", classes="ma-0", no_gutters=True, style=f"height: {_HEIGHT};"):
            with v3.VCol(cols=8, classes="d-flex flex-column sv-scene-col", style=f"height: {_HEIGHT};"):
                with html.Div(v_if="!fields.length", classes="pa-2 overflow-y-auto sv-frames"):
                    html.Div("this run has no mesh; its pictures:", classes="text-caption")
                    html.Img(v_for="p in pictures", key="p.caption", src=("p.src",), style="width: 100%;")
                with html.Div(v_if="fields.length", classes="d-flex", style="flex: 1 1 auto; min-height: 300px;"):
                    with html.Div(style="position: relative; flex: 1 1 auto;", classes="sv-scene"):
                        self.view = vtk.VtkLocalView(self.plotter.ren_win, style="position: absolute; inset: 0;",
                                                     after_scene_loaded=self._scene_loaded)
                    with html.Div(v_show="fields.length", style="position: relative; width: 110px; flex: none;"):
                        self._colourbar(html)
                with html.Div(v_show="n_steps > 1", classes="px-4"):
                    v3.VSlider(v_model=("step",), min=0, max=("n_steps - 1",), step=1, show_ticks="always",
                               label="ICP step", hide_details=True, classes="sv-step", thumb_label=True)
                    html.Div("{{ step_labels[step] || '' }}", classes="text-caption")
            with v3.VCol(cols=4, classes="overflow-y-auto pa-2", style=f"height: {_HEIGHT};"):
                with v3.VTable(density="compact", classes="sv-facts"), html.Tbody(), \
                        html.Tr(v_for="f in facts", key="f.label"):
                    html.Td("{{ f.label }}", classes="text-medium-emphasis")
                    html.Td("{{ f.text }}")
                html.Div("{{ n }}", v_for="n in notes", classes="text-red text-caption")
                with html.Div(v_for="p in (fields.length ? pictures : [])", key="p.caption", classes="mt-2"):
                    html.Div("{{ p.caption }}", classes="text-caption")
                    html.Img(src=("p.src",), style="width: 100%;")

    def _layout(self) -> None:
        from trame.ui.vuetify3 import SinglePageLayout
        from trame.widgets import html, vtk
        from trame.widgets import vuetify3 as v3

        with SinglePageLayout(self.server, full_height=True) as layout:
            layout.title.set_text("singval view")
            with layout.toolbar:
                html.Div("{{ page == 'run' ? title : '' }}", classes="text-subtitle-1 mx-2 sv-title")
                v3.VSpacer()
                self._toolbar(v3)
            with layout.content, v3.VContainer(fluid=True, classes="pa-0 fill-height"):
                if self.database:
                    self._table(v3, html)
                self._scene(v3, html, vtk)
            if self.view is not None and self.run is not None:
                self.view.update()
