"""The viewer without a browser: path checks and messages, the run folder's facts and bounds, the database
table against sqlite3, the offline HTML export and sv.show's static picture."""

from __future__ import annotations

import json
import math
import re

import meshio
import numpy as np
import pytest
from typer.testing import CliRunner

from singval.cli import app
from singval.view.database import load_table
from singval.view.errors import ViewError
from singval.view.runfolder import field_bound, load_run, run_facts
from singval.view.server import resolve

from .conftest import db_rows

pytest.importorskip("trame", reason="the viewer needs the view extra: pip install 'singval[view]'")


def test_resolve_paths_and_messages(tmp_path, bar_run, bar_batch):
    assert resolve(bar_run) == (bar_run, False)
    assert resolve(bar_batch / "results.sqlite") == (bar_batch / "results.sqlite", True)
    assert resolve(bar_batch) == (bar_batch / "results.sqlite", True)  # a batch output folder: its database
    with pytest.raises(ViewError, match="no such file"):
        resolve(tmp_path / "nope")
    with pytest.raises(ViewError, match="no result.json"):
        resolve(tmp_path)
    (tmp_path / "x.sqlite").write_text("not a database")
    with pytest.raises(ViewError, match="not a SQLite results database"):
        resolve(tmp_path / "x.sqlite")
    r = CliRunner().invoke(app, ["view", str(tmp_path), "--no-browser"])
    assert r.exit_code == 2 and "no result.json" in r.output and "Traceback" not in r.output


def test_run_folder_fields_bounds_and_facts(bar_run):
    run = load_run(bar_run)
    res = json.loads((bar_run / "result.json").read_text())
    mesh = meshio.read(bar_run / "mesh.vtu")
    assert set(run.fields) == set(mesh.cell_data) and run.fields[0] == "distortion"
    assert field_bound(run.result, "distortion") == 2.0  # bcd(k = 2), from the config
    assert field_bound(run.result, "sigma_max") is None  # bcd bounds no sigma_max
    assert field_bound(run.result, "det") == 0.0  # orientation is certified
    facts = dict(run_facts(run.result))
    assert facts["status"] == res["status"] == "certified"
    assert facts["flips"] == "0"
    assert facts["solver"].startswith(res["solver"]["name"])
    assert float(facts["max distortion"]) == pytest.approx(np.concatenate(mesh.cell_data["distortion"]).max(),
                                                           rel=1e-5)
    assert "convergence" in run.pictures


def test_database_table_matches_sqlite(bar_batch):
    db = bar_batch / "results.sqlite"
    table = {r["run_key"]: r for r in load_table(db)}
    rows = db_rows(db)
    assert len(table) == len(rows) == 2
    for r in rows:
        t = table[r["run_key"]]
        assert t["solver"] == r["solver"] and t["status"] == r["status"]
        assert math.isclose(t["max_distortion"], r["max_distortion"]) and math.isclose(t["time"], r["total_time"])
        k = json.loads(r["sweep"])["constraints.0.k"]
        assert t["sweep"] == f"constraints.0.k={k}"
        assert t["folder"] == r["output_path"]


def test_export_html_is_one_offline_file(bar_run, tmp_path):
    out = tmp_path / "scene.html"
    r = CliRunner().invoke(app, ["view", str(bar_run), "--export", str(out), "--field", "sigma_max"])
    assert r.exit_code == 0, r.output
    text = out.read_text(encoding="utf-8")
    # nothing to fetch: no script/link/img pointing at another file or host
    refs = re.findall(r"""<(?:script|link|img)[^>]+(?:src|href)\s*=\s*["']([^"']+)""", text)
    assert all(u.startswith("data:") for u in refs), refs
    assert "OfflineLocalView.load" in text and "singval-panel" in text
    smax = np.concatenate(meshio.read(bar_run / "mesh.vtu").cell_data["sigma_max"])
    assert f"{smax.max():.4g}" in text  # the colour bar's top is the field's maximum
    r = CliRunner().invoke(app, ["view", str(bar_run), "--export", str(out), "--field", "nope"])
    assert r.exit_code == 2 and "cell fields" in r.output


def test_show_static_png_outside_jupyter(bar_run):
    from singval.view import show

    img = show(bar_run, field="distortion")
    import io

    from PIL import Image

    pix = np.asarray(Image.open(io.BytesIO(img.data)).convert("RGB"), dtype=int)
    drawn = np.any(np.abs(pix - 255) > 24, axis=2)
    assert drawn.mean() > 0.02
    with pytest.raises(ViewError, match="cell fields"):
        show(bar_run, field="nope")
    with pytest.raises(ViewError, match="run folder or a map result"):
        show(42)


def test_show_in_a_kernel_gives_the_widget_and_fetches_nothing(bar_run):
    """sv.show inside a Jupyter kernel: pyvista's trame (client, vtk.js) widget, and trame-vtklocal (which would
    download VTK's WebAssembly build) stays unloaded."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(
        f"import sys, singval as sv\nw = sv.show({str(bar_run)!r})\n"
        "print(type(w).__name__, 'trame_vtklocal.module.wasm' in sys.modules)\nw")]
    nbclient.NotebookClient(nb, timeout=300, kernel_name="python3").execute()
    outs = nb.cells[0].outputs
    text = "".join(o.get("text", "") for o in outs if o.get("output_type") == "stream" and o.get("name") == "stdout")
    assert text.split()[-1] == "False", text
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for o in outs), outs
