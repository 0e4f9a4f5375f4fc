"""Helpers of the browser tests: a ``singval view`` server process, headless Chromium (Debian's, driven
through the DevTools protocol by playwright, never a downloaded browser) and picture checks on screenshots.

Waiting is on events: the server's URL line on its stdout, and screenshots polled until they show what
is waited for (with a deadline).
"""

from __future__ import annotations

import io
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
URL_PREFIX = "singval view: serving "
#: Where a test copies its screenshots when set (``SINGVAL_SCREENSHOTS=docs/img``).
SHOTS_ENV = "SINGVAL_SCREENSHOTS"
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                 "--disable-gpu-sandbox", "--no-first-run", "--disable-dev-shm-usage"]


def chromium_path() -> str | None:
    """The system Chromium (``SINGVAL_CHROMIUM``, else ``chromium`` / ``chromium-browser`` on PATH)."""
    env = os.environ.get("SINGVAL_CHROMIUM")
    if env:
        return env if Path(env).exists() else None
    for name in ("chromium", "chromium-browser"):
        p = shutil.which(name)
        if p:
            return p
    return None


def _default_signals() -> None:
    """In the child: default handlers, so SIGTERM/SIGINT stop it even when the tests run under nohup or in
    the background (which leave SIGHUP / SIGINT ignored)."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT):
        signal.signal(s, signal.SIG_DFL)


def pump(proc: subprocess.Popen) -> queue.Queue[str | None]:
    """The lines of ``proc``'s (text) stdout as they come, on a queue filled by a daemon thread; None after the
    last line."""
    q: queue.Queue[str | None] = queue.Queue()

    def run() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            q.put(line)
        q.put(None)

    threading.Thread(target=run, daemon=True).start()
    return q


def stop_group(proc: subprocess.Popen, grace: float) -> None:
    """SIGTERM to ``proc``'s process group (it was started in its own session), SIGKILL if it is still there
    after ``grace`` s."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=grace)
        except ProcessLookupError:
            pass


class Viewer:
    """``python -m singval.cli view PATH --no-browser --port 0`` as a process; ``url`` once it is ready."""

    def __init__(self, path: Path, timeout: float = 180.0) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, env.get("PYTHONPATH", "").split(os.pathsep))])
        self.t_start = time.perf_counter()
        self.proc = subprocess.Popen([sys.executable, "-m", "singval.cli", "view", str(path), "--no-browser",
                                      "--port", "0"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
                                     start_new_session=True, preexec_fn=_default_signals)
        self.lines: list[str] = []
        self._q = pump(self.proc)
        self.url = self._wait_url(timeout)
        self.t_ready = time.perf_counter()

    def _wait_url(self, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while True:
            try:
                line = self._q.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                self.stop()
                raise TimeoutError(f"singval view printed no URL in {timeout:g} s:\n{''.join(self.lines)}") from None
            if line is None:
                self.proc.wait()
                raise RuntimeError(f"singval view exited ({self.proc.returncode}) before serving:\n"
                                   + "".join(self.lines))
            self.lines.append(line)
            if line.startswith(URL_PREFIX):
                return line[len(URL_PREFIX):].strip()

    def stop(self) -> None:
        """SIGTERM to the server's process group, SIGKILL if it is still there after 20 s."""
        stop_group(self.proc, 20)
        if self.proc.stdout is not None:
            self.proc.stdout.close()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def image(png: bytes) -> np.ndarray:
    """RGB array (h, w, 3) of a PNG."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def foreground(img: np.ndarray, background: tuple[int, int, int] = (255, 255, 255), tol: int = 24) -> np.ndarray:
    """Mask (h, w) of the pixels that differ from the background colour by more than ``tol`` in a channel."""
    return np.any(np.abs(img - np.asarray(background, dtype=np.int16)) > tol, axis=2)


def poll(check: Callable[[], object], *, timeout: float = 90.0, every: float = 0.2, what: str = "") -> object:
    """Call ``check`` until it returns something other than None / False (returned), or fail after ``timeout``
    seconds."""
    deadline = time.monotonic() + timeout
    while True:
        out = check()
        if out is not None and out is not False:
            return out
        if time.monotonic() > deadline:
            raise TimeoutError(f"waited {timeout:g} s for {what or check}")
        time.sleep(every)


#: Rows at the top and bottom of the canvas covered by the toolbar's shadow and trame's footer.
EDGE_PX = (8, 30)


def canvas_shot(page) -> np.ndarray:
    """Screenshot of the scene's canvas (the vtk.js view), without the rows under the toolbar and footer."""
    return image(page.locator(".sv-scene canvas").first.screenshot())[EDGE_PX[0]:-EDGE_PX[1]]


def wait_for_picture(page, *, min_fraction: float = 0.01, timeout: float = 90.0) -> np.ndarray:
    """Poll the canvas until more than ``min_fraction`` of its pixels are not background; return that shot."""
    def drawn():
        if page.locator(".sv-scene canvas").count() == 0:
            return None
        img = canvas_shot(page)
        return img if foreground(img).mean() > min_fraction else None

    return poll(drawn, timeout=timeout, what="a picture on the canvas")  # type: ignore[return-value]


def save_shot(page, tmp_path: Path, name: str) -> Path:
    """Full-page screenshot into ``tmp_path`` (and into ``$SINGVAL_SCREENSHOTS`` when set)."""
    out = tmp_path / name
    page.screenshot(path=str(out))
    dest = os.environ.get(SHOTS_ENV)
    if dest:
        Path(dest).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out, Path(dest) / name)
    return out


def launch(playwright, executable: str):
    """Headless Chromium from ``executable`` (software WebGL: SwiftShader)."""
    return playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS, headless=True)


def first_picture(folder: Path, browser, *, viewport=(1400, 900)) -> dict:
    """Start ``singval view folder``, open it in ``browser`` (a playwright Browser), wait for the first picture.

    Returns
    -------
    dict
        ``server_ready`` (s from the process start to the URL line), ``page_to_picture`` (s from the page
        request to a drawn canvas), ``total`` (process start to picture), ``foreground`` (fraction of drawn
        canvas pixels).
    """
    with Viewer(folder) as srv:
        page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        try:
            cpu0 = _browser_cpu()
            t0 = time.perf_counter()
            page.goto(srv.url)
            img = wait_for_picture(page)
            t1 = time.perf_counter()
            cpu = _browser_cpu() - cpu0
        finally:
            page.close()
    return {"server_ready": srv.t_ready - srv.t_start, "page_to_picture": t1 - t0, "total": t1 - srv.t_start,
            "foreground": float(foreground(img).mean()), "chromium_cpu": cpu}


def _browser_cpu() -> float:
    """CPU seconds (user + system) used so far by this process's Chromium children (NaN without psutil)."""
    try:
        import psutil
    except ImportError:
        return float("nan")
    total = 0.0
    for p in psutil.Process().children(recursive=True):
        try:
            if "chrom" in p.name():
                t = p.cpu_times()
                total += t.user + t.system
        except psutil.Error:
            continue
    return total
