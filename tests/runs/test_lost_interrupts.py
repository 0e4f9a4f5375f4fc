"""A stop request that Python drops still stops the run.

Seen with ``singval run`` stopped by Ctrl-C in its first seconds (2 of 60 tries): the ``KeyboardInterrupt`` was
raised inside llvmlite's ``ObjectRef.__del__`` / a ctypes callback while numba loaded a kernel, Python printed
"Exception ignored ..." and the run went on to ``certified``, exit 0. The handlers now record the request
(:mod:`singval.interrupts`) and the loops raise it at their next checkpoint.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator

import numpy as np
import pytest

from singval import interrupts
from singval.runs.signals import restore_interrupt, stop_on_signals


class _RaisesInFinaliser:
    """Sends ``signum`` to this process from ``__del__``: the handler's ``KeyboardInterrupt`` is dropped by Python."""

    def __init__(self, signum: int) -> None:
        self.signum = signum

    def __del__(self) -> None:
        signal.raise_signal(self.signum)


def drop_an_interrupt(signum: int = signal.SIGTERM) -> None:
    """A stop that lands in a finaliser; returns normally (that is the bug being guarded against).

    Checks that Python did drop it: the ``KeyboardInterrupt`` reached ``sys.unraisablehook``.
    """
    dropped: list[BaseException | None] = []
    old_hook = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: dropped.append(unraisable.exc_value)
    try:
        obj = _RaisesInFinaliser(signum)
        del obj
    finally:
        sys.unraisablehook = old_hook
    assert len(dropped) == 1 and isinstance(dropped[0], KeyboardInterrupt), dropped


@pytest.fixture
def python_sigint() -> Iterator[None]:
    """SIGINT with Python's default handler (under ``nohup`` / ``&`` the test process inherits it ignored)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        interrupts.clear()


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_dropped_interrupt_is_raised_at_the_next_checkpoint(python_sigint, signum) -> None:
    reached = []
    with pytest.raises(KeyboardInterrupt, match=signal.Signals(signum).name), stop_on_signals():
        drop_an_interrupt(signum)  # Python drops the exception: execution goes on
        assert interrupts.requested() == signal.Signals(signum).name
        reached.append("after the drop")
        interrupts.checkpoint()
        reached.append("after the checkpoint")
    assert reached == ["after the drop"]
    assert interrupts.requested() is None  # the block's exit forgets it: the next run starts clean


def test_dropped_interrupt_is_raised_at_the_end_of_the_block(python_sigint) -> None:
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"), stop_on_signals():
        drop_an_interrupt()
    assert interrupts.requested() is None


def test_ignored_sigint_stays_ignored() -> None:
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with stop_on_signals():
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    finally:
        signal.signal(signal.SIGINT, old)


def test_batch_child_handlers_record_too(python_sigint) -> None:
    old_term = signal.getsignal(signal.SIGTERM)
    try:
        restore_interrupt()
        drop_an_interrupt(signal.SIGINT)
        with pytest.raises(KeyboardInterrupt, match="SIGINT"):
            interrupts.checkpoint()
    finally:
        signal.signal(signal.SIGTERM, old_term)


def test_re_anchoring_loop_stops_at_the_iteration_after_a_dropped_interrupt(python_sigint) -> None:
    import singval as sv
    from tests.iterate.test_loop import geodesic_problem

    Gb = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 degrees about z
    records = []

    def callback(rec):
        records.append(rec)
        drop_an_interrupt()

    prob, _ = geodesic_problem(np.eye(3), Gb, 6)
    free, _ = geodesic_problem(np.eye(3), Gb, 6)
    untouched = sv.solve(free, solver="CLARABEL")
    assert untouched.n_iterations >= 2  # without the stop the loop takes more than one main solve
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"), stop_on_signals():
        sv.solve(prob, solver="CLARABEL", callback=callback)
    assert len(records) == 1


def test_admm_stops_within_check_every_iterations_of_a_dropped_interrupt(python_sigint, monkeypatch) -> None:
    from singval.apps.deformation import deform
    from singval.mesh import bar
    from singval.solvers.admm import loop as admm_loop
    from tests.solvers.admm.test_inexact import bend

    V, T = bar(5, 2, 2)
    steps = {"n": 0}
    real_step = admm_loop.AdmmLoop._step

    def counting_step(self, run):
        steps["n"] += 1
        real_step(self, run)

    monkeypatch.setattr(admm_loop.AdmmLoop, "_step", counting_step)
    deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver="SINGVAL_ADMM", max_iters=1)
    one_solve = steps["n"]
    assert one_solve > 20  # a first solve of this bend takes many ADMM iterations: room to stop inside it

    steps["n"] = 0

    def dropping_step(self, run):
        steps["n"] += 1
        if steps["n"] == 3:
            drop_an_interrupt()
        real_step(self, run)

    monkeypatch.setattr(admm_loop.AdmmLoop, "_step", dropping_step)
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"), stop_on_signals():
        deform(V, T, bend(V), energy="arap", constraint="bcd", k=1.3, init="aaap", solver="SINGVAL_ADMM",
               max_iters=1)
    from singval.solvers.admm.options import AdmmOptions

    assert steps["n"] <= 3 + AdmmOptions().check_every < one_solve


def test_a_stop_while_numba_compiles_waits_for_the_next_checkpoint(python_sigint) -> None:
    from numba.core.compiler_lock import global_compiler_lock

    reached = []
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"), stop_on_signals():
        with global_compiler_lock:  # what numba holds while it compiles or loads a kernel from its cache
            signal.raise_signal(signal.SIGTERM)
            reached.append("inside the compile")  # not raised here: llvmlite's callbacks would drop it
        assert interrupts.requested() == "SIGTERM"
        reached.append("after the compile")
        interrupts.checkpoint()
        reached.append("after the checkpoint")
    assert reached == ["inside the compile", "after the compile"]
