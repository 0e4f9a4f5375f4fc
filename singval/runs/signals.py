"""Stopping a run or a batch the same way wherever it was started.

A shell starts background jobs (``cmd &``, ``nohup cmd``) with SIGINT and SIGQUIT ignored, and
children inherit that, so nothing in singval relies on the inherited SIGINT disposition:

- :func:`restore_interrupt` gives SIGINT its Python default back (``KeyboardInterrupt``); a batch's
  run processes call it first thing (they are stopped by their batch, not by a terminal).
- :func:`stop_on_signals` turns SIGTERM (and SIGHUP, unless ignored as under ``nohup``) into
  ``KeyboardInterrupt`` for its duration, so ``kill PID`` unwinds like Ctrl-C: staging folders are
  removed, no row is written for an unfinished run, exit code 130.

Every stop also goes through :func:`raise_interrupt`, which records it in :mod:`singval.interrupts` before
raising: an interrupt that lands in a finaliser or a ctypes callback (numba loading a kernel) is dropped by
Python, and the loops' :func:`singval.interrupts.checkpoint` raises it again.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

from singval import interrupts

__all__ = ["STOP_SIGNALS", "interrupt_in", "interrupts_unwrapped", "raise_interrupt", "restore_interrupt",
           "stop_on_signals"]

#: Signals that :func:`stop_on_signals` turns into ``KeyboardInterrupt``.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


def raise_interrupt(signum: int, frame: Any) -> None:
    """Signal handler: record the stop (:mod:`singval.interrupts`), raise ``KeyboardInterrupt`` (names the signal).

    While numba compiles or loads a kernel (its compiler lock is held) the stop is only recorded: raised there, it
    lands in llvmlite's ctypes callbacks, which drop it, and can leave LLVM half-done. The next checkpoint raises it.
    """
    name = signal.Signals(signum).name
    interrupts.request(name)
    if _numba_compiling():
        return
    raise KeyboardInterrupt(name)


def _numba_compiling() -> bool:
    """Whether this thread holds numba's compiler lock (False when numba was never imported)."""
    lock_module = sys.modules.get("numba.core.compiler_lock")
    lock = getattr(lock_module, "global_compiler_lock", None)
    try:
        return bool(lock is not None and lock.is_locked())
    except Exception:  # a numba without is_locked(): raise as usual
        return False


def restore_interrupt() -> None:
    """SIGINT raises ``KeyboardInterrupt`` again (even if this process inherited it ignored), SIGTERM too.

    For processes whose parent stops them (a batch's runs): call once, from the main thread.
    """
    interrupts.clear()
    signal.signal(signal.SIGINT, raise_interrupt)
    signal.signal(signal.SIGTERM, raise_interrupt)


def interrupt_in(exc: BaseException) -> KeyboardInterrupt | None:
    """The ``KeyboardInterrupt`` behind ``exc`` (itself, or in its ``__cause__`` / ``__context__`` chain), or None.

    A signal that arrives while a compiled (numba) kernel runs surfaces as ``SystemError: CPUDispatcher(...)
    returned a result with an exception set``, with the ``KeyboardInterrupt`` as its cause.
    """
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


@contextlib.contextmanager
def interrupts_unwrapped() -> Iterator[None]:
    """Inside the block, an interrupt wrapped by a compiled kernel (a ``SystemError`` caused by it) is re-raised
    as the ``KeyboardInterrupt`` it is, so callers' ``except KeyboardInterrupt`` sees every Ctrl-C / SIGTERM."""
    try:
        yield
    except SystemError as exc:
        interrupt = interrupt_in(exc)
        if interrupt is None:
            raise
        raise interrupt from None


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGTERM (and SIGHUP unless ignored) raise ``KeyboardInterrupt`` inside the block.

    A no-op outside the main thread (signal handlers can only be set there). SIGINT is left as
    inherited: a job started with ``&`` or ``nohup`` keeps ignoring it, as its user asked; when it has
    Python's default (``KeyboardInterrupt``) it goes through :func:`raise_interrupt` too, so it is recorded.
    A stop recorded in the block and lost on the way is raised at the block's end.
    """
    if threading.current_thread() is not threading.main_thread():
        with interrupts_unwrapped():
            yield
        return
    old: dict[int, Any] = {}
    for sig in (*STOP_SIGNALS, signal.SIGINT):
        current = signal.getsignal(sig)
        if sig == signal.SIGHUP and current == signal.SIG_IGN:
            continue  # nohup: hang-ups are meant to be ignored
        if sig == signal.SIGINT and current is not signal.default_int_handler:
            continue  # ignored (a background job) or someone else's handler: left alone
        old[sig] = current
        signal.signal(sig, raise_interrupt)
    interrupts.clear()
    try:
        with interrupts_unwrapped():
            yield
            interrupts.checkpoint()
    finally:
        interrupts.clear()
        for signum, handler in old.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
