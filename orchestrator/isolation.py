"""``run(..., isolated=True)``: one run in a child process.

Why: a Python process that loaded pythonfmu 0.7.0 FMUs can abort at interpreter exit (a use after
free in pythonfmu's exit-time destructor, see :func:`orchestrator.cli.entry`), and a crash in an
FMU's native code takes its host process with it. Run in a child, the FMUs never load in the
caller's process: the child (started with multiprocessing's ``spawn`` method, so it shares no
state with the caller, notebooks included) sends the :class:`~orchestrator.scenarios.RunResult`
back through a pipe and leaves through ``os._exit``.

What comes back is what :func:`~orchestrator.scenarios.run` gives in-process: the same
``RunResult`` (a failed simulation too), the same :class:`~orchestrator.errors.UserError` for
bad input, :class:`~orchestrator.errors.RunInterrupted` with the partial result for Ctrl-C.
A child that dies without a result (a crash in native code, killed) raises a
:class:`~orchestrator.errors.SimulationError` naming its exit status or signal.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import sys

from .errors import RunInterrupted, SimulationError

__all__ = ["run_isolated"]

# How long the caller waits, after Ctrl-C, for the child to send what it recorded.
INTERRUPT_GRACE_S = 60.0


def _child(conn, ssp, kwargs: dict, with_progress: bool) -> None:
    """The child process: one run, its outcome sent as one message, then ``os._exit``."""
    import faulthandler

    from .errors import UserError
    from .scenarios import run

    faulthandler.enable()  # a crash in native code says so on the child's stderr
    if with_progress:
        kwargs["progress"] = lambda k, n, t: conn.send(("progress", k, n, t))
    try:
        message = ("result", run(ssp, **kwargs))
    except RunInterrupted as exc:
        message = ("interrupted", exc.result)
    except UserError as exc:
        message = ("raise", exc)
    except BaseException as exc:  # noqa: BLE001 - everything goes back to the caller
        message = ("raise", exc)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the message short
    try:
        data = pickle.dumps(message)
    except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
        data = pickle.dumps(("raise", RuntimeError(f"{type(message[1]).__name__}: {message[1]} ({exc})")))
    try:
        conn.send_bytes(data)
        conn.close()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _died(proc) -> SimulationError:
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            how = f"of signal {signal.Signals(-code).name}"
        except ValueError:
            how = f"of signal {-code}"
    else:
        how = f"with exit code {code}"
    return SimulationError(
        f"run(isolated=True): the child process (pid {proc.pid}) died {how} before sending its "
        "result (a crash in an FMU's native code?)"
    )


def run_isolated(ssp, kwargs: dict, progress=None):
    """:func:`orchestrator.scenarios.run` ``(ssp, **kwargs)`` in a child process (module
    docstring); ``progress(k, n, t)`` is called here, with the child's progress."""
    ctx = multiprocessing.get_context("spawn")
    receiver, sender = ctx.Pipe(duplex=False)
    proc = ctx.Process(
        target=_child, args=(sender, ssp, dict(kwargs), progress is not None), name="iwm-cosim run"
    )
    proc.start()
    sender.close()
    message = None
    try:
        try:
            message = _receive(receiver, progress)
        except KeyboardInterrupt:
            # Ctrl-C in a terminal reached the child too; from a notebook it did not: pass it on,
            # then wait for what the child recorded
            if proc.is_alive():
                try:
                    os.kill(proc.pid, signal.SIGINT)
                except OSError:
                    pass
            if receiver.poll(INTERRUPT_GRACE_S):
                message = _receive(receiver, None)
            if message is None or message[0] != "interrupted":
                raise
    finally:
        receiver.close()
        proc.join(timeout=INTERRUPT_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()
    if message is None:
        raise _died(proc)
    kind, payload = message
    if kind == "result":
        return payload
    if kind == "interrupted":
        raise RunInterrupted(payload)
    raise payload


def _receive(receiver, progress):
    """The child's final message (progress messages on the way go to ``progress``); ``None`` if
    the child died before sending it."""
    while True:
        try:
            data = receiver.recv_bytes()
        except EOFError:
            return None
        message = pickle.loads(data)
        if message[0] == "progress":
            if progress is not None:
                progress(*message[1:])
            continue
        return message
