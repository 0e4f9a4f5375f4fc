"""``singval run`` stopped by SIGTERM (``kill PID``) or Ctrl-C unwinds: exit 130, no staging folder left,
whatever signal dispositions the shell that started the tests gave them (processes started with defaults)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BAR = ROOT / "configs" / "bar_arap_bcd.yaml"
#: Generous bound (s) of a wait on an event; reached only when the event never comes (then the test fails).
EVENT_WAIT = 600.0


def default_signals() -> None:
    """preexec_fn: default dispositions (``nohup`` / ``&`` leave SIGINT, SIGQUIT, SIGHUP ignored)."""
    for s in (signal.SIGINT, signal.SIGQUIT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(s, signal.SIG_DFL)


def wait_for(what, event, proc):
    deadline = time.monotonic() + EVENT_WAIT
    while time.monotonic() < deadline:
        if event():
            return
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (exit {proc.returncode}) before {what}: {proc.stdout.read()!r}")
        time.sleep(0.1)
    raise AssertionError(f"gave up waiting for {what}")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_run_stopped_mid_run_leaves_nothing(tmp_path, sig):
    out = tmp_path / "run"
    # the paper's grid: minutes of solving, so the signal certainly arrives mid-run
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-m", "singval.cli", "run", str(BAR), "--set", "mesh.counts=[30,5,5]",
                             "--out", str(out), "--quiet"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=default_signals)
    try:
        wait_for("the run's staging folder", lambda: list(tmp_path.glob(".run.partial-*")), proc)
        proc.send_signal(sig)
        output = proc.communicate(timeout=EVENT_WAIT)[0].decode()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, output
    assert "interrupted" in output and "Traceback" not in output
    assert not out.exists() and not list(tmp_path.iterdir())
