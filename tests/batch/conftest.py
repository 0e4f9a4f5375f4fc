"""Helpers of the batch tests: the tiniest bar (5 x 2 x 2 vertices, 24 tets, 3 solves per run)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from typer.testing import CliRunner

from singval.cli import app

ROOT = Path(__file__).resolve().parents[2]
BAR = ROOT / "configs" / "bar_arap_bcd.yaml"
SQUARE = ROOT / "configs" / "square_eqc_2d.yaml"
TINY = ["--set", "mesh.counts=[5,2,2]", "--set", "loop.max_iters=3"]
FAULT_CHILD = Path(__file__).with_name("fault_child.py")
sys.path.insert(0, str(ROOT / "tests"))  # for the shared testkit
from testkit import db_rows as rows  # noqa: E402,F401  (the batch tests import these from here)
from testkit import exclusive_lock  # noqa: E402,F401


def cli(*args: str):
    """Invoke the singval CLI in-process; returns click's Result (output = stdout + stderr)."""
    return CliRunner().invoke(app, [str(a) for a in args])


def cli_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *[p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]])
    return env


#: Generous bound (s) of every wait on an event in these tests: only reached when the event never comes
#: (then the test fails saying what it waited for); never a statement about speed.
EVENT_WAIT = 600.0


def default_signals() -> None:
    """preexec_fn: the dispositions a terminal gives a foreground job (``make test &`` or ``nohup`` ignore
    SIGINT/SIGQUIT/SIGHUP and children inherit that)."""
    for sig in (signal.SIGINT, signal.SIGQUIT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def cli_process(*args: str, **kw) -> subprocess.Popen:
    """The singval CLI as a separate process (its own session, so its whole process group can be checked),
    started with default signal dispositions whatever this test process inherited."""
    return subprocess.Popen([sys.executable, "-m", "singval.cli", *map(str, args)], cwd=kw.pop("cwd", ROOT),
                            env=kw.pop("env", cli_env()), stdout=kw.pop("stdout", subprocess.PIPE),
                            stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=default_signals, **kw)


def wait_for(what: str, event: Callable[[], object], proc: subprocess.Popen | None = None,
             timeout: float = EVENT_WAIT, interval: float = 0.1) -> object:
    """Poll ``event()`` until it returns something truthy (returned); fail naming ``what`` if ``proc`` ends
    first or after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = event()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
            raise AssertionError(f"the process ended (exit {proc.returncode}) before {what}:\n{out}")
        time.sleep(interval)
    raise AssertionError(f"gave up waiting for {what}")


def group_pids(pgid: int) -> list[int]:
    """Live processes of process group ``pgid``, read from /proc (zombies are not live)."""
    out = []
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = st.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            out.append(int(st.parent.name))
    return out


def group_gone(pgid: int) -> bool:
    """No process of process group ``pgid`` is left (zombies of it count as gone)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return not group_pids(pgid)


FAULT_VARS = ("SINGVAL_BATCH_CHILD", "SINGVAL_FAULT_MODE", "SINGVAL_FAULT_WHEN", "SINGVAL_FAULT_MARK")


def fault_env(monkeypatch, mode: str, when: str, mark: Path | None = None) -> dict:
    """Make runs whose constraints.0.k equals ``when`` misbehave (``segv``: crash; ``sleep``: hang; the hanging
    run's process writes its pid into ``mark`` first). Returns the environment for a CLI process."""
    monkeypatch.setenv("SINGVAL_BATCH_CHILD", f"{sys.executable} {FAULT_CHILD}")
    monkeypatch.setenv("SINGVAL_FAULT_MODE", mode)
    monkeypatch.setenv("SINGVAL_FAULT_WHEN", when)
    if mark is not None:
        monkeypatch.setenv("SINGVAL_FAULT_MARK", str(mark))
    return {**cli_env(), **{k: os.environ[k] for k in FAULT_VARS if k in os.environ}}


@pytest.fixture(scope="session")
def dask_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True
