"""The two kinds of failure the orchestrator reports (the CLI maps them to exit codes 2 and 1)."""

from __future__ import annotations

__all__ = ["UserError", "SspError", "SimulationError", "RunInterrupted", "one_line", "did_you_mean"]


def one_line(text: object) -> str:
    """``text`` on one line, all of it: its non-empty lines joined by "; " (fmpy, for one, puts
    the reasons on the lines after a colon)."""
    return "; ".join(ln.strip() for ln in str(text).splitlines() if ln.strip()).replace(":; ", ": ")


def did_you_mean(name: str, choices, n: int = 3) -> str:
    """``'; did you mean a, b?'``: the (up to ``n``) ``choices`` closest to a mistyped ``name``
    (:func:`difflib.get_close_matches`), to end an error message with; ``''`` if none is close."""
    import difflib

    close = difflib.get_close_matches(name, list(choices), n=n)
    return f"; did you mean {', '.join(close)}?" if close else ""


class UserError(Exception):
    """Bad input (a file, element, variable or option named in the one-line message): exit code 2."""


class SspError(UserError):
    """A malformed, invalid, unsupported or hostile SSP, SSD or SSV file."""


class SimulationError(Exception):
    """The simulation failed (an FMU failed, a non-finite value crossed a connection): exit code 1.

    ``time`` is the communication point at which it failed and ``instance`` the component that
    failed (``None`` when the failure is not one component's).
    """

    def __init__(self, message: str, *, time: float | None = None, instance: str | None = None):
        super().__init__(message)
        self.time = time
        self.instance = instance


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C or SIGTERM (exit code 130). A ``KeyboardInterrupt``, so it stops a
    script as Ctrl-C does; ``result`` is the :class:`~orchestrator.core.simulation.RunResult` with status
    ``'interrupted'`` and what was recorded until then."""

    def __init__(self, result):
        super().__init__(result.error)
        self.result = result

    def __reduce__(self):  # pickled back from a process pool's worker with its result
        return (type(self), (self.result,))
