"""`singval view` in a real browser: headless Chromium (Debian's package) loads the served page of a run
folder and of a results database made here; the checks are on screenshots and on the page's text against
values read independently from mesh.vtu (meshio) and results.sqlite (sqlite3)."""

from __future__ import annotations

import math

import meshio
import numpy as np
import pytest

from .browser import Viewer, canvas_shot, chromium_path, foreground, launch, poll, save_shot, wait_for_picture
from .conftest import db_rows

playwright_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed: pip install "
                                     "'singval[view]'")
CHROMIUM = chromium_path()
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (Debian: apt-get install "
                                "chromium; `make test` installs it when run as root)")
VIEWPORT = {"width": 1400, "height": 900}


@pytest.fixture(scope="module")
def browser():
    with playwright_api.sync_playwright() as pw:
        b = launch(pw, CHROMIUM)
        yield b
        b.close()


def _choose(page, select_class: str, option: str) -> None:
    page.locator(f".{select_class} .v-field").first.click()
    page.locator(".v-overlay--active .v-list-item", has_text=option).first.click()


def _colourbar(page) -> tuple[str, str]:
    return page.locator(".sv-clim-hi").inner_text().strip(), page.locator(".sv-clim-lo").inner_text().strip()


def _pieces(mask: np.ndarray) -> int:
    """Horizontally separate drawn pieces: runs of canvas columns holding drawn pixels, split by gaps of
    at least 2% of the width (the colour bar is an HTML element, not on the canvas)."""
    cols = mask.any(axis=0)
    idx = np.flatnonzero(cols)
    if idx.size == 0:
        return 0
    gaps = np.diff(idx) - 1
    return 1 + int(np.sum(gaps >= 0.02 * mask.shape[1]))


def test_run_page_draws_and_field_switch_changes_picture(browser, bar_run, tmp_path):
    mesh = meshio.read(bar_run / "mesh.vtu")
    cells = {k: np.concatenate(v) for k, v in mesh.cell_data.items()}
    with Viewer(bar_run) as srv:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(srv.url)
        first = wait_for_picture(page)
        fg = foreground(first)
        assert fg.mean() > 0.02, f"only {fg.mean():.3%} of the canvas is drawn"
        # the mesh is drawn in colours (viridis), not only grey shading: some drawn pixels are far from grey
        drawn = first[fg]
        assert np.mean(drawn.max(axis=1) - drawn.min(axis=1) > 60) > 0.2
        # facts and colour bar against the files: bcd(2) bound, status from result.json
        body = page.inner_text("body")
        assert "certified" in body and "bcd bound" in body
        poll(lambda: page.locator(".sv-bound").inner_text().strip() == "bound 2", what="the bound mark")
        hi, lo = _colourbar(page)
        dist = cells["distortion"]
        # the rule of the run's pictures (viz.colors): bottom 1 (a distortion's floor), top the bound 2, within
        # 1.25x of the data's maximum
        assert dist.max() <= 2.0 <= 1.25 * dist.max()
        assert float(hi) == pytest.approx(2.0, rel=1e-3)
        assert float(lo) == 1.0
        save_shot(page, tmp_path, "view-run.png")

        _choose(page, "sv-field", "sigma_max")
        changed = poll(lambda: (lambda img: img if np.abs(img - first).max(axis=2).mean() > 5 else None)(
            canvas_shot(page)), what="the picture to change after choosing sigma_max")
        diff = np.abs(changed - first).max(axis=2) > 24
        assert diff[fg].mean() > 0.2, "most drawn pixels should change colour with the field"
        smax = cells["sigma_max"]
        poll(lambda: float(_colourbar(page)[0]) == pytest.approx(smax.max(), rel=1e-3),
             what=f"colour bar top = max sigma_max {smax.max():.4g}")
        assert page.locator(".sv-bound").is_hidden()  # bcd certifies no sigma_max bound

        assert _pieces(fg) == 1
        _choose(page, "sv-show", "both")  # the rest mesh to the left of the deformed one: two pieces
        poll(lambda: _pieces(foreground(canvas_shot(page))) == 2, what="the rest mesh beside the deformed one")
        page.close()


def test_database_page_lists_runs_and_opens_one(browser, bar_batch, tmp_path):
    db = bar_batch / "results.sqlite"
    rows = db_rows(db)
    assert len(rows) == 2
    with Viewer(db) as srv:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(srv.url)
        table_rows = page.locator(".sv-table tbody tr")
        poll(lambda: table_rows.count() == len(rows), what=f"{len(rows)} rows in the table")
        texts = table_rows.all_inner_texts()
        for r in rows:
            k = r["sweep"].split(":")[1].strip(" }")
            line = next((t for t in texts if f"constraints.0.k={k}" in t), None)
            assert line is not None, (k, texts)
            assert r["solver"] in line and r["status"] in line
            assert any(math.isclose(float(w), r["max_distortion"], rel_tol=1e-3)
                       for w in line.split() if w.replace(".", "", 1).isdigit())
        save_shot(page, tmp_path, "view-database.png")

        def first_sweep() -> str:
            return table_rows.first.inner_text()

        header = page.locator(".sv-table thead th", has_text="max distortion")
        header.click()  # ascending: the k = 2 run (max distortion <= 2) first
        poll(lambda: "k=2" in first_sweep() or None, what="ascending sort by max distortion")
        header.click()  # descending
        poll(lambda: "k=3" in first_sweep() or None, what="descending sort by max distortion")

        page.locator(".sv-search input").fill("k=3")  # filter
        poll(lambda: table_rows.count() == 1, what="one row after filtering k=3")
        table_rows.first.click()  # opens that run's page
        wait_for_picture(page)
        assert page.locator(".sv-back").is_visible()
        poll(lambda: float(_colourbar(page)[0]) >= 3.0 - 1e-9, what="the k = 3 run's colour bar")
        page.close()


def test_first_picture_time_45k_tets(browser, big_run, record_property):
    """Reported, not asserted: the first picture of a 45k-tet run folder (see benchmarks/view_first_picture.py)."""
    from .browser import first_picture

    t = first_picture(big_run, browser)
    record_property("first_picture", t)
    print(f"\n45k tets: server ready {t['server_ready']:.2f} s, page -> picture {t['page_to_picture']:.2f} s, "
          f"process start -> picture {t['total']:.2f} s")
    assert t["foreground"] > 0.02


def test_icp_step_slider_moves_the_source(browser, tmp_path):
    from .bigrun import make_icp_like_run

    folder = make_icp_like_run(tmp_path / "icp")
    with Viewer(folder) as srv:
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(srv.url)
        last = wait_for_picture(page)
        assert page.locator(".sv-step").is_visible() and page.locator(".sv-target").is_visible()
        assert page.locator(".sv-bound").inner_text().strip() == "bound 1.5"  # k_max on isometric distortion
        page.locator(".sv-step .v-slider-thumb").first.focus()
        page.keyboard.press("Home")  # step 0: the source at rest, coloured 1.0 instead of 2.0
        first = poll(lambda: (lambda img: img if np.abs(img - last).max(axis=2).mean() > 2 else None)(
            canvas_shot(page)), what="the picture to change with the ICP step")
        assert (np.abs(first - last).max(axis=2) > 24).mean() > 0.01
        poll(lambda: "n = 0" in page.inner_text(".sv-scene-col"), what="the step label n = 0")
        page.close()


def test_exported_html_draws_offline(browser, bar_run, tmp_path):
    """--export: the file alone, every request other than file:/data:/blob: refused, draws the mesh and shows
    the facts panel."""
    from typer.testing import CliRunner

    from singval.cli import app

    out = tmp_path / "scene.html"
    assert CliRunner().invoke(app, ["view", str(bar_run), "--export", str(out)]).exit_code == 0
    ctx = browser.new_context(viewport=VIEWPORT, offline=True)
    page = ctx.new_page()
    outside: list[str] = []

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            return r.continue_()
        outside.append(r.request.url)
        return r.abort()

    page.route("**/*", route)
    page.goto(out.as_uri())
    poll(lambda: foreground(canvas_of(page)).mean() > 0.01 or None, what="the exported scene drawn")
    poll(lambda: page.locator("#singval-panel").is_visible() or None, what="the facts panel")
    assert "certified" in page.inner_text("#singval-panel")
    assert outside == []
    ctx.close()


def canvas_of(page) -> np.ndarray:
    from .browser import image

    c = page.locator("canvas")
    return image(c.first.screenshot())[:, :-400] if c.count() else np.zeros((1, 1, 3), dtype=np.int16) + 255
