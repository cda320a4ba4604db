"""The entry point: :func:`main` (arguments in, exit code out) and the console script :func:`entry`."""

from __future__ import annotations

import contextlib
import faulthandler
import logging
import os
import signal
import sys

from orchestrator.cli.parser import build_parser
from orchestrator.cli.terminal import PROG, StdoutError, check_io, emit, stdout_failed
from orchestrator.core import interrupts
from orchestrator.core.errors import SimulationError, UserError, one_line

__all__ = ["main", "entry"]


class _Formatter(logging.Formatter):
    """The tool's own log lines as ``iwm-cosim: message``; a library's (Dask's, fmpy's) carry its
    logger name and level instead, so they are not mistaken for the tool's."""

    def format(self, record: logging.LogRecord) -> str:
        message = record.getMessage()
        if record.name == "root" or record.name.split(".")[0] == "orchestrator":
            return f"{PROG}: {message}"
        return f"{record.name} {record.levelname}: {message}"


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    wants_json = "--json" in (sys.argv[1:] if argv is None else argv)
    interrupts.reset()
    try:
        check_io(tmpdir=False)  # before --help writes to stdout
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return int(exc.code or 0) if isinstance(exc.code, int) else 0
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_Formatter())
        logging.basicConfig(
            level=logging.DEBUG if args.verbose else logging.WARNING, handlers=[handler], force=True
        )
        check_io()  # io limits (tests/test_io_limits.py): TMPDIR usable, stdout failures caught
        if getattr(args, "plots", False):  # the commands' set_defaults say what they do
            from orchestrator.study.plots import matplotlib_config_dir

            matplotlib_config_dir()  # before any worker process starts: they inherit it
        if getattr(args, "ssp", "") is None:
            from orchestrator.study.scenario_run import default_ssp

            args.ssp = str(default_ssp())
        # Commands that step FMUs in this process stop at the master's safe points; the others
        # (a sweep's or the paper study's own process waits for its workers, validate, export...)
        # at once, as before: they have no step loop to wait for
        with interrupts.deferred() if getattr(args, "steps_fmus", False) else interrupts.immediate():
            code = args.func(args)
        received = interrupts.requested()
        if received is not None and code == 0:
            name = signal.Signals(received).name
            print(f"{PROG}: {name} received after the work was done: its results are whole", file=sys.stderr)
            return 130
        return code
    except UserError as exc:
        message = one_line(exc) or type(exc).__name__
        print(f"{PROG}: error: {message}", file=sys.stderr)
        if wants_json:
            emit({"status": "error", "error": message})
        return 2
    except SimulationError as exc:
        print(f"{PROG}: simulation failed: {exc}", file=sys.stderr)
        if wants_json:
            emit({"status": "failed", "error": str(exc)})
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - never a bare traceback
        if isinstance(exc, StdoutError):  # full or closed: what --out holds is kept
            return stdout_failed(str(exc))
        print(f"{PROG}: internal error: {type(exc).__name__}: {exc}".splitlines()[0], file=sys.stderr)
        if wants_json:
            emit({"status": "failed", "error": f"internal error: {type(exc).__name__}: {exc}"})
        return 1


def _late(signum, frame):
    """Before and after :func:`main`'s work (parsing, exiting), a signal ends the process at once:
    nothing is running that would need stopping, and nothing is left to write."""
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    os._exit(130)


def entry() -> None:
    """The console script: :func:`main` and its exit code. Ctrl-C and SIGTERM are handled alike
    (:mod:`orchestrator.core.interrupts`): instances freed, what was recorded written, exit code 130."""
    for s in interrupts.SIGNALS:
        signal.signal(s, _late)
    faulthandler.enable()  # a crash in native code says so on stderr, with the Python stack
    sys.exit(main())
