"""Executors: where the runs of a batch execute.

Both run every run in a fresh process (``python -m singval.runs.batch.child``, through
:mod:`~singval.runs.batch.process`), so a crash or a solver segfault loses only that run; its parent
records it as ``crashed`` with the exit code and the tail of its stderr.

``local``
    :class:`LocalExecutor`: up to ``workers`` child processes at a time on this machine.
``dask``
    :class:`DaskExecutor`: each run is a ``dask.distributed`` task that starts the child process on a
    worker (``scheduler`` joins an existing cluster, else a ``LocalCluster`` with ``workers``
    single-threaded workers is started for the batch). The output folder and the configs must be on
    a file system the workers see under the same paths.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from singval.errors import SingvalError
from singval.runs.batch.process import CHILD_ENV, INTERRUPTED, ChildProcess, Task, run_isolated

__all__ = [
    "CHILD_ENV",
    "DASK_INSTALL_HINT",
    "INTERRUPTED",
    "ChildProcess",
    "DaskExecutor",
    "ExecutorError",
    "LocalExecutor",
    "Task",
    "default_workers",
    "make_executor",
    "run_isolated",
]

log = logging.getLogger(__name__)

DASK_INSTALL_HINT = ("--executor dask needs dask.distributed, which is not installed; install it with "
                     "pip install 'singval[dask]' (or pip install 'dask[distributed]')")


class ExecutorError(SingvalError):
    """An executor cannot start (dask missing, scheduler not answering, bad worker count)."""


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


class LocalExecutor:
    """Up to ``workers`` child processes at a time on this machine.

    Parameters
    ----------
    workers : int, optional
        Default: the number of cores.
    timeout : float, optional
        Per-run time limit in seconds.
    command : list of str, optional
        The child's command (tests substitute a wrapper).
    threads : int, optional
        Threads of the numerical libraries per run (default 1).
    """

    name = "local"

    def __init__(self, workers: int | None = None, timeout: float | None = None,
                 command: Sequence[str] | None = None, threads: int | None = 1) -> None:
        self.workers = int(workers or default_workers())
        if self.workers < 1:
            raise ExecutorError(f"--workers must be at least 1 (got {workers})")
        self.timeout = timeout
        self.command = list(command) if command else None
        self.threads = threads
        self._running: list[ChildProcess] = []

    def describe(self) -> str:
        return f"local, {self.workers} worker process{'es' if self.workers != 1 else ''}"

    def run(self, tasks: Sequence[Task], on_start: Callable[[Task], None] | None = None
            ) -> Iterator[tuple[Task, dict]]:
        """Yield ``(task, fields)`` as runs finish (in completion order)."""
        pending = list(tasks)
        pending.reverse()
        try:
            while pending or self._running:
                while pending and len(self._running) < self.workers:
                    t = pending.pop()
                    if on_start:
                        on_start(t)
                    self._running.append(ChildProcess(t, command=self.command, timeout=self.timeout,
                                                      threads=self.threads))
                finished = [(c, r) for c in self._running if (r := c.poll()) is not None]
                for c, r in finished:
                    self._running.remove(c)
                    yield c.task, r
                if not finished:
                    time.sleep(0.1)
        finally:
            self.close()

    def close(self) -> None:
        """Stop the runs still going, all at once (their staging folders are removed by the children)."""
        running, self._running = self._running, []
        for c in running:
            with contextlib.suppress(Exception):
                c.stop()
        for c in running:
            with contextlib.suppress(Exception):
                c.kill()
                c._finish(c.proc.returncode or 0)


def _dask_task(task: dict, command: list[str] | None, timeout: float | None, threads: int | None) -> dict:
    """What a Dask worker runs: one child process (module-level, so it pickles by reference)."""
    return run_isolated(task, command=command, timeout=timeout, threads=threads)


def _probe_scheduler(address: str, timeout: float) -> None:
    """Ask the scheduler at ``address`` who it is, giving up after ``timeout`` seconds.

    ``distributed.Client`` waits forever for a peer that accepts the connection but never answers
    (its handshake read has no time limit), so the address is checked here first.

    Raises
    ------
    ExecutorError
        No answer within ``timeout``, a refused connection, or a peer that is not a Dask scheduler.
    """
    import asyncio
    import concurrent.futures

    from distributed.comm import connect

    async def ask() -> Any:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    hint = "check the address (tcp://host:port) and that the scheduler runs"
    pool = concurrent.futures.ThreadPoolExecutor(1)  # own event loop, whatever the caller runs
    try:
        answer = pool.submit(asyncio.run, ask()).result(timeout + 5.0)
    except (concurrent.futures.TimeoutError, TimeoutError):
        raise ExecutorError(f"--scheduler {address}: no answer from the Dask scheduler within {timeout:g} s; "
                            f"{hint}") from None
    except (OSError, ValueError, TypeError) as exc:
        raise ExecutorError(f"--scheduler {address}: cannot reach a Dask scheduler ({type(exc).__name__}: "
                            f"{' '.join(str(exc).split())[:200]}); {hint}") from None
    except Exception as exc:  # a peer speaking another protocol
        raise ExecutorError(f"--scheduler {address}: the peer did not answer like a Dask scheduler "
                            f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]}); {hint}") from None
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        raise ExecutorError(f"--scheduler {address}: the peer is not a Dask scheduler (it answered "
                            f"{str(answer)[:80]!r}); {hint}")


@contextlib.contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """Start the LocalCluster's worker processes with SIGINT ignored (they inherit it through exec), so Ctrl-C at
    a terminal, which reaches the whole process group, stops the batch and its runs (they restore SIGINT
    themselves) and not the workers, which printed a traceback each; the batch then closes the cluster. Only
    in the main thread (where signal handlers can be set)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class DaskExecutor:
    """Runs as ``dask.distributed`` tasks, each starting the run's own process on a worker.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``); None starts a ``LocalCluster``.
    workers : int, optional
        Workers of the ``LocalCluster`` (default: the number of cores); ignored with ``scheduler``.
    connect_timeout : float
        Seconds to wait for the scheduler before failing with :class:`ExecutorError`.
    timeout, command, threads
        As for :class:`LocalExecutor`.

    Raises
    ------
    ExecutorError
        dask is not installed (with the install command), or the scheduler does not answer.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, connect_timeout: float = 10.0,
                 timeout: float | None = None, command: Sequence[str] | None = None, threads: int | None = 1) -> None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ExecutorError(DASK_INSTALL_HINT) from None
        self.scheduler = scheduler
        self.workers = int(workers or default_workers())
        if self.workers < 1:
            raise ExecutorError(f"--workers must be at least 1 (got {workers})")
        self.connect_timeout = float(connect_timeout)
        self.timeout = timeout
        self.command = list(command) if command else None
        self.threads = threads
        self.cluster: Any = None  # distributed's LocalCluster / Client once started
        self.client: Any = None
        self._futures: list = []
        self._start()

    def _start(self) -> None:
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler:
            t0 = time.perf_counter()
            _probe_scheduler(self.scheduler, self.connect_timeout)
            try:
                with dask.config.set({"distributed.comm.timeouts.connect": f"{self.connect_timeout}s"}):
                    self.client = Client(self.scheduler, timeout=self.connect_timeout, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ExecutorError(f"--scheduler {self.scheduler}: no answer from the Dask scheduler within "
                                    f"{self.connect_timeout:g} s ({type(exc).__name__}: "
                                    f"{' '.join(str(exc).split())[:200]}); check the address (tcp://host:port) "
                                    "and that the scheduler runs") from None
            except ValueError as exc:
                raise ExecutorError(f"--scheduler {self.scheduler}: not a scheduler address ({exc}); give e.g. "
                                    "tcp://127.0.0.1:8786") from None
            log.info("joined Dask scheduler %s in %.1f s", self.scheduler, time.perf_counter() - t0)
        else:
            with _workers_ignore_ctrl_c():
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster, set_as_default=False)

    def describe(self) -> str:
        if self.scheduler:
            n = len(self.client.scheduler_info().get("workers", {})) if self.client is not None else 0
            return f"dask, scheduler {self.scheduler} ({n} worker{'s' if n != 1 else ''})"
        return f"dask, LocalCluster of {self.workers} single-threaded worker{'s' if self.workers != 1 else ''}"

    def run(self, tasks: Sequence[Task], on_start: Callable[[Task], None] | None = None
            ) -> Iterator[tuple[Task, dict]]:
        from dataclasses import asdict

        from distributed import as_completed

        by_key: dict[str, Task] = {}
        futures = []
        for t in tasks:
            by_key[t.key] = t
            if on_start:
                on_start(t)
            futures.append(self.client.submit(_dask_task, asdict(t), self.command, self.timeout, self.threads,
                                              key=f"singval-run-{t.key}-{time.time_ns()}", pure=False, retries=0))
        self._futures = futures
        task_of = {f.key: by_key[f.key.split("-")[2]] for f in futures}
        try:
            for fut in as_completed(futures, loop=self.client.loop):
                t = task_of[fut.key]
                try:
                    fields = fut.result()
                except Exception as exc:  # the worker died under the task, or the task could not run
                    fields = {"status": "crashed", "exit_code": None,
                              "message": f"crashed: the Dask task failed ({type(exc).__name__}: {exc})",
                              "error": f"{type(exc).__name__}: {exc}", "output_path": None,
                              "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
                yield t, fields
        finally:
            self._cancel()

    def _cancel(self) -> None:
        """Cancel the tasks of the last :meth:`run` still pending (the client stays up for the next one)."""
        with contextlib.suppress(Exception):
            if self._futures and self.client is not None:
                self.client.cancel(self._futures)
        self._futures = []

    def close(self) -> None:
        self._cancel()
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close()
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close()
        self.client = self.cluster = None


def make_executor(kind: str = "local", *, workers: int | None = None, scheduler: str | None = None,
                  connect_timeout: float = 10.0, timeout: float | None = None,
                  command: Sequence[str] | None = None, threads: int | None = 1) -> Any:
    """``local`` or ``dask`` (``scheduler`` implies dask)."""
    kind = (kind or "local").lower()
    if scheduler and kind == "local":
        raise ExecutorError("--scheduler needs --executor dask")
    if kind == "local":
        return LocalExecutor(workers=workers, timeout=timeout, command=command, threads=threads)
    if kind == "dask":
        return DaskExecutor(scheduler=scheduler, workers=workers, connect_timeout=connect_timeout, timeout=timeout,
                            command=command, threads=threads)
    raise ExecutorError(f"unknown --executor {kind!r}; use local or dask")
