"""What the command line writes: one JSON object on stdout (:func:`emit`), notes on stderr, and a
stdout that cannot be written (full, closed, a closed pipe) said in one line, not a traceback."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable

__all__ = ["PROG", "emit", "say", "check_io", "stdout_failed", "StdoutError"]

PROG = "iwm-cosim"


def emit(obj: dict) -> None:
    """``obj`` as one JSON line on stdout. If stdout cannot be written, :class:`StdoutError`
    (``main`` ends the command with exit code 1); while an error is being reported (``main``'s
    except branches), that is said on stderr instead, and the error's exit code stands."""
    from orchestrator.core.jsonio import dumps

    reporting = sys.exc_info()[1] is not None
    text = dumps(obj) + "\n"
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except (StdoutError, OSError, ValueError, AttributeError) as exc:
        reason = str(exc) if isinstance(exc, StdoutError) else _stdout_reason(exc)
        if not reporting:
            raise StdoutError(reason) from None
        stdout_failed(reason)


class StdoutError(Exception):
    """stdout cannot be written; the message says why ("No space left on device", ...)."""


def _stdout_reason(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return "it is closed"  # ValueError: a closed file; AttributeError: no stdout (None)


class _Stdout:
    """The process's stdout, each write flushed at once, a failure raised as :class:`StdoutError`:
    so a full or closed stdout fails the command where it writes (``main`` says so in one line,
    exit code 1), not at the interpreter's flush at exit (a traceback, exit code 120), and is
    never taken for an ``OSError`` of the command's own files. ``stream`` None: fd 1 was closed."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            if self._stream is None:
                raise ValueError("closed")
            n = self._stream.write(text)
            self._stream.flush()
        except (OSError, ValueError) as exc:
            raise StdoutError(_stdout_reason(exc)) from None
        return n

    def flush(self) -> None:
        try:
            if self._stream is not None:
                self._stream.flush()
        except (OSError, ValueError) as exc:
            raise StdoutError(_stdout_reason(exc)) from None

    @property
    def closed(self) -> bool:
        return self._stream is None or self._stream.closed

    def __getattr__(self, name):  # fileno, isatty, encoding, buffer, ...
        stream = self.__dict__.get("_stream")
        if stream is None:
            raise AttributeError(name)
        return getattr(stream, name)


def check_io(tmpdir: bool = True) -> None:
    """Before a command runs (called once by ``main``): the temporary folder FMUs are extracted
    to (:func:`orchestrator.core.files.check_tmpdir`), and the process's stdout wrapped in
    :class:`_Stdout`. A stdout closed at start (``>&-``) gets /dev/null on fd 1 too, so that no
    file the command opens becomes fd 1 (where an FMU's native prints would land)."""
    from orchestrator.core.files import check_tmpdir

    if sys.stdout is None:
        try:
            os.fstat(1)
        except OSError:
            fd = os.open(os.devnull, os.O_WRONLY)
            if fd != 1:
                os.dup2(fd, 1)
                os.close(fd)
        sys.stdout = _Stdout(None)
    elif sys.stdout is sys.__stdout__:  # not a caller's redirection (a test's capture, ...)
        sys.stdout = _Stdout(sys.stdout)
    if tmpdir:
        check_tmpdir()


def stdout_failed(reason: str) -> int:
    """Say (on stderr) that stdout cannot be written, and point fd 1 at /dev/null, so that the
    interpreter's flush at exit does not fail again (the recipe of Python's docs for a closed
    pipe, signal module, "Note on SIGPIPE"). Returns the exit code, 1."""
    if sys.stderr is not None:
        with contextlib.suppress(OSError, ValueError):
            print(f"{PROG}: error: cannot write to stdout: {reason}", file=sys.stderr, flush=True)
    with contextlib.suppress(OSError, ValueError, AttributeError):
        fd = sys.stdout.fileno()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    return 1


def say(command: str) -> Callable[[str], None]:
    """A note on stderr for ``command`` (a metric window that is not the scenario's, ...)."""
    return lambda text: print(f"{PROG} {command}: note: {text}", file=sys.stderr, flush=True)
