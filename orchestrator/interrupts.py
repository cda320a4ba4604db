"""Ctrl-C and SIGTERM, acted on where it is safe.

Python raises ``KeyboardInterrupt`` wherever the main thread happens to be when the signal
arrives: inside an FMU's ``fmi2Instantiate`` (a half-built instance, then a crash when it is
freed), inside a ``__del__`` of numba's compiler (where the exception is swallowed and the run
goes on), or between the last step and the writing of the results (which are then lost). Within
:func:`deferred` a first signal only records the request; the master acts on it at its next
:func:`check` (between two macro steps, two instantiations) by raising ``KeyboardInterrupt``
there, and a command that has finished says so with exit code 130.

Two ways out of a run stuck inside an FMU, both said on stderr: a second signal raises at once,
wherever it lands; and a first one that arrives while the master steps (:func:`stepping`) and
is not acted on within :data:`GRACE_S` (an FMU's ``fmi2DoStep`` that blocks) is sent again by
the process itself. Outside the step loop (instantiating FMUs, compiling their kernels, writing
results) only a second signal forces it: a ``KeyboardInterrupt`` there is what crashes.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["GRACE_S", "SIGNALS", "check", "deferred", "immediate", "requested", "reset", "stepping"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)
GRACE_S = 5.0  # s a first signal waits for a safe point while the master steps
_state: dict = {"depth": 0, "signal": None, "stepping": False, "timer": None}


def requested() -> int | None:
    """The signal number received within :func:`deferred` and not yet reset, else ``None``."""
    return _state["signal"]


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a signal was received (called by the master at safe points)."""
    if _state["signal"] is not None:
        _cancel()
        raise KeyboardInterrupt


def reset() -> None:
    """Forget a received signal (for a caller that has acted on it and goes on)."""
    _cancel()
    _state["signal"] = None


@contextmanager
def stepping() -> Iterator[None]:
    """Marks the master's step loop, where a first signal not acted on within :data:`GRACE_S`
    is forced (module docstring)."""
    outer = _state["stepping"]
    _state["stepping"] = True
    try:
        yield
    finally:
        _state["stepping"] = outer


def _cancel() -> None:
    timer, _state["timer"] = _state["timer"], None
    if timer is not None:
        timer.cancel()


def _force(signum: int) -> None:  # on the timer's thread
    if _state["signal"] is not None and _state["stepping"] and _state["timer"] is not None:
        os.write(2, f"iwm-cosim: no macro step ended within {GRACE_S:g} s: stopping at once\n".encode())
        _state["timer"] = None
        os.kill(os.getpid(), signum)  # a real signal: it also cuts short a blocking call


def _handler(signum, frame):
    if _state["signal"] is not None:
        if _state["timer"] is not None:  # not sent by _force, which said so
            os.write(2, b"iwm-cosim: second interrupt: stopping at once\n")
        raise KeyboardInterrupt
    _state["signal"] = signum
    timer = threading.Timer(GRACE_S, _force, args=(signum,))
    timer.daemon = True
    _state["timer"] = timer
    timer.start()
    name = signal.Signals(signum).name
    os.write(
        2,
        f"iwm-cosim: {name} received: stopping at the next safe point, with what was recorded "
        "written (send it again to stop at once)\n".encode(),
    )


@contextmanager
def deferred() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM are recorded and acted on at :func:`check` (module
    docstring). Nested blocks share the outer one's handlers; off the main thread (where Python
    cannot install signal handlers) the block changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outer = _state["depth"] == 0
    previous = {}
    if outer:
        _state["signal"] = None
        for s in SIGNALS:
            previous[s] = signal.signal(s, _handler)
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if outer:
            _cancel()
            for s, h in previous.items():
                signal.signal(s, h if h is not None else signal.SIG_DFL)


def _raise(signum, frame):
    raise KeyboardInterrupt


@contextmanager
def immediate() -> Iterator[None]:
    """Within the block, SIGTERM raises ``KeyboardInterrupt`` as Ctrl-C does, at once (for a
    process that runs no FMU, such as a sweep's, whose workers run them)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
