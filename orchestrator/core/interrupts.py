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
a watchdog thread. Outside the step loop (instantiating FMUs, compiling their kernels, writing
results) only a second signal forces it: a ``KeyboardInterrupt`` there is what crashes. While
instances are freed (:func:`holding`) no signal raises. Both ways need the FMU to be running
Python (a pythonfmu FMU's code, ours included) or a system call: Python acts on a signal only
between its own bytecodes, so native code that loops without returning is stopped by SIGKILL
alone.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = [
    "GRACE_S",
    "SIGNALS",
    "check",
    "deferred",
    "holding",
    "immediate",
    "requested",
    "reset",
    "stepping",
]

SIGNALS = (signal.SIGINT, signal.SIGTERM)
GRACE_S = 5.0  # s a first signal waits for a safe point while the master steps
_POLL_S = 0.1
# Plain assignments only: the handler runs between two bytecodes of the main thread, which may
# hold any lock at that moment (so it takes none and starts no thread).
_state: dict = {
    "depth": 0,
    "signal": None,  # the first signal received, until reset
    "since": 0.0,  # its time.monotonic()
    "acted": False,  # check() raised for it
    "forced": False,  # the watchdog re-sent it
    "stepping": False,
    "holding": False,
    "stop": None,  # the running watchdog's stop flag (a list, so each thread has its own)
}


def requested() -> int | None:
    """The signal number received within :func:`deferred` and not yet reset, else ``None``."""
    return _state["signal"]


def check() -> None:
    """Raise ``KeyboardInterrupt`` if a signal was received (called by the master at safe points)."""
    if _state["signal"] is not None:
        _state["acted"] = True
        raise KeyboardInterrupt


def reset() -> None:
    """Forget a received signal (for a caller that has acted on it and goes on)."""
    _state.update(signal=None, since=0.0, acted=False, forced=False)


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


@contextmanager
def holding() -> Iterator[None]:
    """Within the block (freeing instances, removing folders) no signal raises, not even a
    second one: it is recorded, and acted on after."""
    outer = _state["holding"]
    _state["holding"] = True
    try:
        yield
    finally:
        _state["holding"] = outer


def _watch(stop: list) -> None:
    """The watchdog thread: re-sends a first signal that the step loop has not acted on within
    :data:`GRACE_S` (a real signal: it also cuts a blocking system call short)."""
    while not stop:
        time.sleep(_POLL_S)
        signum = _state["signal"]
        if (
            signum is not None
            and not (_state["acted"] or _state["forced"] or _state["holding"])
            and _state["stepping"]
            and time.monotonic() - _state["since"] > GRACE_S
        ):
            _state["forced"] = True
            os.write(2, f"iwm-cosim: no macro step ended within {GRACE_S:g} s: stopping at once\n".encode())
            os.kill(os.getpid(), signum)


def _handler(signum, frame):
    if _state["signal"] is None:
        _state.update(signal=signum, since=time.monotonic())
        name = signal.Signals(signum).name
        os.write(
            2,
            f"iwm-cosim: {name} received: stopping at the next safe point, with what was recorded "
            "written (send it again to stop at once)\n".encode(),
        )
        return
    if _state["holding"]:
        return
    if _state["forced"]:  # the watchdog's: moot once the loop acted or ended
        if _state["acted"] or not _state["stepping"]:
            return
    else:
        os.write(2, b"iwm-cosim: second interrupt: stopping at once\n")
    _state["acted"] = True
    raise KeyboardInterrupt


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
        reset()
        stop: list = []
        _state["stop"] = stop
        threading.Thread(target=_watch, args=(stop,), name="iwm-cosim-interrupts", daemon=True).start()
        for s in SIGNALS:
            previous[s] = signal.signal(s, _handler)
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if outer:
            _state["stop"].append(True)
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
