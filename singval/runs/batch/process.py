"""One run of a batch in its own process: the :class:`Task` handed over, the :class:`ChildProcess` that runs
``python -m singval.runs.batch.child`` with one thread per numerical library, and :func:`run_isolated` (start
and wait, what a Dask task does on its worker).

A crash or a solver segfault loses only that run; its parent records it as ``crashed`` with the exit code
and the tail of its stderr. Stopping closes the child's stdin and sends SIGTERM, then SIGKILL after a grace
period (decision 19).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CHILD_ENV", "INTERRUPTED", "ChildProcess", "Task", "default_child_command", "run_isolated"]

log = logging.getLogger(__name__)

#: Thread counts of numerical libraries in each run's process unless already set in the environment:
#: one thread per run (the batch runs several at once; timings stay comparable).
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
               "NUMEXPR_NUM_THREADS")


#: Status of a run stopped by an interruption; never written to the store.
INTERRUPTED = "interrupted"


#: Environment variable replacing the command of a run's process (shell words), e.g. to wrap every run
#: in ``nice`` or ``xvfb-run``; the command must end up running ``python -m singval.runs.batch.child``.
CHILD_ENV = "SINGVAL_BATCH_CHILD"


def default_child_command() -> list[str]:
    """``python -m singval.runs.batch.child`` (or ``$SINGVAL_BATCH_CHILD``)."""
    custom = os.environ.get(CHILD_ENV)
    if custom:
        import shlex

        return shlex.split(custom)
    return [sys.executable, "-m", "singval.runs.batch.child"]


def _child_env(threads: int | None) -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    env.setdefault("PYVISTA_OFF_SCREEN", "true")
    env.setdefault("PYTHONUNBUFFERED", "1")
    if threads:
        for k in _THREAD_ENV:
            env.setdefault(k, str(threads))
    if "SINGVAL_SKIP_RENDER_PROBE" not in env and _rendering_ok():
        # probed once here (a 2 s subprocess) instead of once in every run's process
        env["SINGVAL_SKIP_RENDER_PROBE"] = "1"
    # the child imports singval the way this process did
    import singval

    root = str(Path(singval.__file__).resolve().parents[1])
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if root not in paths:
        env["PYTHONPATH"] = os.pathsep.join([root, *paths])
    return env


def _rendering_ok() -> bool:
    """Whether off-screen rendering works on this machine (cached per process)."""
    try:
        from singval.viz import rendering_available

        return bool(rendering_available()[0])
    except Exception as exc:  # no pyvista, ...: every run probes for itself
        log.debug("rendering probe failed: %s", exc)
        return False


@dataclass
class Task:
    """One run handed to an executor: the spec (plain data), its output folder and log file."""

    key: str
    spec: dict
    out: str
    force: bool
    log_path: str


def _tail(path: str, n: int = 25) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            lines = fh.readlines()
    except OSError:
        return ""
    return "".join(lines[-n:]).strip()


def _signal_name(code: int) -> str:
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


class ChildProcess:
    """A run in its own process (non-blocking: :meth:`poll`).

    Parameters
    ----------
    task : Task
    command : list of str
        The child's command line (default ``python -m singval.runs.batch.child``).
    timeout : float, optional
        Seconds after which the run is killed and recorded as ``timeout``.
    threads : int, optional
        Thread count of the numerical libraries in the child (unless set in the environment).
    """

    def __init__(self, task: Task, command: Sequence[str] | None = None, timeout: float | None = None,
                 threads: int | None = 1) -> None:
        self.task = task
        self.timeout = timeout
        self._tmp = tempfile.mkdtemp(prefix="singval-run-")
        self.result_path = os.path.join(self._tmp, "result.json")
        Path(task.log_path).parent.mkdir(parents=True, exist_ok=True)
        self._log = open(task.log_path, "w", encoding="utf-8")  # noqa: SIM115 - closed in _finish
        self.t0 = time.perf_counter()
        self.proc = subprocess.Popen(list(command or default_child_command()), stdin=subprocess.PIPE,
                                     stdout=self._log, stderr=subprocess.STDOUT, env=_child_env(threads),
                                     close_fds=True)
        msg = {"spec": task.spec, "out": task.out, "force": task.force, "result": self.result_path}
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write((json.dumps(msg) + "\n").encode())
            self.proc.stdin.flush()
        except OSError:  # the child died at once; poll() reports it
            pass
        self.done: dict | None = None

    def poll(self) -> dict | None:
        """The run's fields once its process has ended (crash, timeout included), else None."""
        if self.done is not None:
            return self.done
        rc = self.proc.poll()
        if rc is None:
            if self.timeout is not None and time.perf_counter() - self.t0 > self.timeout:
                self.kill()
                rc = self.proc.wait()
                return self._finish(rc, timed_out=True)
            return None
        return self._finish(rc)

    def wait(self, interval: float = 0.2) -> dict:
        """Block until the run has ended."""
        while (r := self.poll()) is None:
            time.sleep(interval)
        return r

    def stop(self) -> None:
        """Ask the run to stop (non-blocking): close its stdin and send SIGTERM; the child unwinds like
        Ctrl-C and removes its staging folder."""
        with contextlib.suppress(OSError):
            if self.proc.stdin and not self.proc.stdin.closed:
                self.proc.stdin.close()
        if self.proc.poll() is None:
            with contextlib.suppress(OSError):
                self.proc.terminate()

    def kill(self, grace: float = 5.0) -> None:
        """:meth:`stop`, then SIGKILL if the process is still there after ``grace`` s."""
        self.stop()
        try:
            self.proc.wait(grace)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                self.proc.kill()
            self.proc.wait()

    def _finish(self, rc: int, timed_out: bool = False) -> dict:
        elapsed = time.perf_counter() - self.t0
        with contextlib.suppress(OSError):
            if self.proc.stdin and not self.proc.stdin.closed:
                self.proc.stdin.close()
        self._log.close()
        fields: dict | None = None
        if not timed_out and os.path.isfile(self.result_path):
            try:
                with open(self.result_path, encoding="utf-8") as fh:
                    fields = json.load(fh)
            except (OSError, ValueError) as exc:
                log.warning("unreadable result of %s: %s", self.task.key, exc)
        if fields is None:
            tail = _tail(self.task.log_path)
            if timed_out:
                fields = {"status": "timeout", "exit_code": None,
                          "message": f"timeout: killed after {self.timeout:g} s"}
            elif rc in (130, -signal.SIGINT):
                # stopped by Ctrl-C or because its batch went away: not a result, runs again next time
                fields = {"status": INTERRUPTED, "exit_code": rc, "message": "interrupted"}
            else:
                how = f"killed by {_signal_name(rc)}" if rc < 0 else f"exit code {rc}"
                fields = {"status": "crashed", "exit_code": rc, "message": f"crashed: the run's process ended "
                          f"without a result ({how})"}
            fields["error"] = fields["message"] + (f"\n--- last lines of {self.task.log_path}:\n{tail}" if tail else "")
            fields["output_path"] = None
            fields["process_time"] = elapsed
            fields["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        fields["process_time"] = elapsed  # as the parent saw it: start-up, imports and outputs included
        shutil.rmtree(self._tmp, ignore_errors=True)
        self.done = fields
        return fields


def run_isolated(task: Task | dict, command: Sequence[str] | None = None, timeout: float | None = None,
                 threads: int | None = 1) -> dict:
    """Run one task in a child process and wait for it (what a Dask task does on its worker)."""
    task = Task(**task) if isinstance(task, dict) else task
    child = ChildProcess(task, command=command, timeout=timeout, threads=threads)
    try:
        return child.wait()
    finally:
        child.kill()
