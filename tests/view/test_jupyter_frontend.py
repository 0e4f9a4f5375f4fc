"""``sv.show`` in a real Jupyter front end (issue 19): a headless JupyterLab server with this venv's kernel,
a notebook that calls ``sv.show(run_folder)`` and ``sv.show(run_folder, backend="static")``, opened and run in
headless Chromium; the screenshots show a drawn, coloured mesh in the first output (the trame/vtk.js view
inside its iframe) and the static PNG in the second.

The server runs as a child with default signal dispositions in its own session, stopped by SIGTERM to its
process group; waits are on its URL line and on page elements / polled screenshots. Marked ``slow`` and skipped
unless JupyterLab is installed (``pip install jupyterlab``; no extra of ``make test`` has it): about a minute
when it passes (24-58 s at load 3.5-9); 2 of 6 runs timed out (~320 s) before a drawn canvas, undiagnosed, so a
failure saves ``jupyterlab-failure.png`` and the server's log for the next look.
"""

from __future__ import annotations

import json
import os
import queue
import secrets
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .browser import (
    ROOT,
    _default_signals,
    chromium_path,
    foreground,
    image,
    launch,
    poll,
    pump,
    save_shot,
    stop_group,
)

pytest.importorskip("trame", reason="sv.show's inline view needs the view extra: pip install 'singval[view]'")
pytest.importorskip("jupyterlab", reason="the front end is JupyterLab, which no extra of make test installs (about a "
                    "minute per run, and 2 of 6 runs timed out undiagnosed): pip install jupyterlab to run it")
pytest.importorskip("playwright", reason="the browser is driven by playwright: pip install 'singval[view]'")

pytestmark = pytest.mark.slow

#: Generous bound (s) of each wait on an event; reached only when the event never comes.
WAIT = 300.0


def _notebook(run: Path) -> dict:
    cells = [f"import singval as sv\nsv.show({str(run)!r})", f"sv.show({str(run)!r}, backend='static')"]
    return {"cells": [{"cell_type": "code", "execution_count": None, "id": f"c{i}", "metadata": {}, "outputs": [],
                       "source": src} for i, src in enumerate(cells)],
            "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"}},
            "nbformat": 4, "nbformat_minor": 5}


class JupyterLab:
    """``python -m jupyterlab`` on a free 127.0.0.1 port with a random token, serving ``root``."""

    def __init__(self, root: Path) -> None:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.token = secrets.token_hex(16)
        env = {**os.environ, "JUPYTER_CONFIG_DIR": str(root / ".jupyter"), "JUPYTER_RUNTIME_DIR": str(root / ".rt"),
               "PYTHONPATH": os.pathsep.join([str(ROOT), *filter(None, os.environ.get("PYTHONPATH", "").split(
                   os.pathsep))])}
        env.pop("SINGVAL_SHOW_BACKEND", None)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={self.port}",
             "--ServerApp.port_retries=0", f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={root}",
             "--allow-root"], env=env, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=_default_signals)
        self.lines: list[str] = []
        q = pump(self.proc)
        while True:
            try:
                line = q.get(timeout=WAIT)
            except queue.Empty:
                self.stop()
                raise TimeoutError("JupyterLab printed no URL:\n" + "".join(self.lines)) from None
            if line is None:
                raise RuntimeError(f"JupyterLab exited ({self.proc.wait()}):\n" + "".join(self.lines))
            self.lines.append(line)
            if f"127.0.0.1:{self.port}/lab" in line:
                break

    def url(self, path: str) -> str:
        return f"http://127.0.0.1:{self.port}/lab/tree/{path}?token={self.token}"

    def stop(self) -> None:
        stop_group(self.proc, 30)

    def __enter__(self) -> JupyterLab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _coloured(img: np.ndarray) -> float:
    """Fraction of the non-white pixels that are coloured (viridis), not grey."""
    fg = img[foreground(img)]
    return float(np.mean(fg.max(axis=1) - fg.min(axis=1) > 60)) if fg.size else 0.0


def test_sv_show_draws_in_jupyterlab(tmp_path):
    exe = chromium_path()
    if exe is None:
        pytest.skip("no Chromium here (apt-get install chromium; make chromium does it as root)")
    from playwright.sync_api import sync_playwright

    from .bigrun import make_big_run

    run = make_big_run(tmp_path / "run", (11, 5, 5))  # 960 tets
    (tmp_path / "show.ipynb").write_text(json.dumps(_notebook(run)))
    with JupyterLab(tmp_path) as lab, sync_playwright() as pw:
        browser = launch(pw, exe)
        try:
            page = browser.new_page(viewport={"width": 1300, "height": 1400})
            page.goto(lab.url("show.ipynb"))
            page.wait_for_selector(".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=WAIT * 1000)
            page.locator(".lm-MenuBar-itemLabel", has_text="Run").first.click()
            page.locator(".lm-Menu-itemLabel", has_text="Run All Cells").first.click()
            canvases = page.frame_locator(".jp-Cell >> nth=0 >> iframe").locator("canvas")
            canvases.first.wait_for(state="attached", timeout=WAIT * 1000)

            def drawn():
                shown = [c for c in canvases.all() if (box := c.bounding_box()) and box["x"] >= 0]  # vtk.js keeps
                if not shown:  # a second canvas off-screen
                    return None
                img = image(shown[0].screenshot())
                return img if foreground(img).mean() > 0.02 and _coloured(img) > 0.2 else None

            try:
                inline = poll(drawn, timeout=WAIT, what="a coloured mesh on the inline view's canvas")
                static = page.locator(".jp-Cell >> nth=1 >> .jp-OutputArea-output img").first
                static.wait_for(timeout=WAIT * 1000)
                still = poll(lambda: (lambda im: im if foreground(im).mean() > 0.02 else None)(
                    image(static.screenshot())), timeout=WAIT, what="the static PNG in the second output")
            except Exception:
                save_shot(page, tmp_path, "jupyterlab-failure.png")
                (tmp_path / "jupyterlab.log").write_text("".join(lab.lines))
                raise
            save_shot(page, tmp_path, "jupyterlab-show.png")
        finally:
            browser.close()
    assert foreground(inline).mean() > 0.02 and _coloured(inline) > 0.2
    assert foreground(still).mean() > 0.02 and _coloured(still) > 0.2
