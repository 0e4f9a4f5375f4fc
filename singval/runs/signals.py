"""Stopping a run or a batch the same way wherever it was started.

A shell starts background jobs (``cmd &``, ``nohup cmd``) with SIGINT and SIGQUIT ignored, and
children inherit that, so nothing in singval relies on the inherited SIGINT disposition:

- :func:`restore_interrupt` gives SIGINT its Python default back (``KeyboardInterrupt``); a batch's
  run processes call it first thing (they are stopped by their batch, not by a terminal).
- :func:`stop_on_signals` turns SIGTERM (and SIGHUP, unless ignored as under ``nohup``) into
  ``KeyboardInterrupt`` for its duration, so ``kill PID`` unwinds like Ctrl-C: staging folders are
  removed, no row is written for an unfinished run, exit code 130.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["STOP_SIGNALS", "interrupt_in", "interrupts_unwrapped", "raise_interrupt", "restore_interrupt",
           "stop_on_signals"]

#: Signals that :func:`stop_on_signals` turns into ``KeyboardInterrupt``.
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


def raise_interrupt(signum: int, frame: Any) -> None:
    """Signal handler: raise ``KeyboardInterrupt`` in the main thread (names the signal)."""
    raise KeyboardInterrupt(signal.Signals(signum).name)


def restore_interrupt() -> None:
    """SIGINT raises ``KeyboardInterrupt`` again (even if this process inherited it ignored), SIGTERM too.

    For processes whose parent stops them (a batch's runs): call once, from the main thread.
    """
    signal.signal(signal.SIGINT, signal.default_int_handler)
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
    inherited: a job started with ``&`` or ``nohup`` keeps ignoring it, as its user asked.
    """
    if threading.current_thread() is not threading.main_thread():
        with interrupts_unwrapped():
            yield
        return
    old: dict[int, Any] = {}
    for sig in STOP_SIGNALS:
        current = signal.getsignal(sig)
        if sig == signal.SIGHUP and current == signal.SIG_IGN:
            continue  # nohup: hang-ups are meant to be ignored
        old[sig] = current
        signal.signal(sig, raise_interrupt)
    try:
        with interrupts_unwrapped():
            yield
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
