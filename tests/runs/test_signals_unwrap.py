"""A Ctrl-C that lands inside a compiled (numba) kernel surfaces as ``SystemError: CPUDispatcher(...) returned a
result with an exception set`` whose cause is the ``KeyboardInterrupt`` (seen with ``singval run`` stopped mid-solve:
exit 1 and a traceback instead of 130); ``interrupts_unwrapped`` gives the interrupt back."""

from __future__ import annotations

import pytest

from singval.runs.signals import interrupt_in, interrupts_unwrapped, stop_on_signals


def _wrapped_interrupt() -> SystemError:
    try:
        try:
            raise KeyboardInterrupt("SIGINT")
        except KeyboardInterrupt as inner:
            raise SystemError("CPUDispatcher(<function k>) returned a result with an exception set") from inner
    except SystemError as exc:
        return exc


def test_interrupt_found_through_the_cause_chain_and_nothing_else() -> None:
    exc = _wrapped_interrupt()
    assert isinstance(interrupt_in(exc), KeyboardInterrupt) and str(interrupt_in(exc)) == "SIGINT"
    assert interrupt_in(SystemError("a real bug")) is None
    assert interrupt_in(ValueError("x")) is None


@pytest.mark.parametrize("block", [interrupts_unwrapped, stop_on_signals])
def test_wrapped_interrupt_re_raised_as_keyboard_interrupt(block) -> None:
    with pytest.raises(KeyboardInterrupt, match="SIGINT"), block():
        raise _wrapped_interrupt()


@pytest.mark.parametrize("block", [interrupts_unwrapped, stop_on_signals])
def test_other_system_errors_pass_unchanged(block) -> None:
    with pytest.raises(SystemError, match="a real bug"), block():
        raise SystemError("a real bug")
