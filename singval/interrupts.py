"""Stop requests that survive the places where Python drops an exception.

A ``KeyboardInterrupt`` raised by a signal handler while Python runs a finaliser (``__del__``, a weakref
callback) or a ctypes callback is printed as "Exception ignored ..." and lost. numba runs such callbacks
whenever it compiles or loads a kernel (llvmlite's object cache, its ``ObjectRef.__del__``), so a Ctrl-C in
the first seconds of a run could be swallowed and the run went on to the end (exit 0). The handlers of
:mod:`singval.runs.signals` therefore also record the request here, and the long loops (re-anchoring,
phase-I, the ADMM's iterations) and a run's last step before it publishes its folder call
:func:`checkpoint`, which raises the interrupt again if one was requested.

Standard library only, so every layer may call :func:`checkpoint`; it costs one global read when nothing was
requested, and nothing ever is unless a caller installed the handlers (the CLI, a batch's run processes).
"""

from __future__ import annotations

__all__ = ["checkpoint", "clear", "request", "requested"]

_requested: str | None = None


def request(name: str) -> None:
    """Record a stop request (the signal's name); :func:`checkpoint` raises it from now on."""
    global _requested
    _requested = name


def clear() -> None:
    """Forget a recorded request (when the handlers that record them are installed or removed)."""
    global _requested
    _requested = None


def requested() -> str | None:
    """The recorded request's name, or None."""
    return _requested


def checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if a stop was requested (and perhaps lost in a finaliser); else nothing."""
    if _requested is not None:
        raise KeyboardInterrupt(_requested)
