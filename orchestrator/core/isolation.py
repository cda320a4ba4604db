"""One run in a child process: :func:`run_isolated` (``orchestrator.run(..., isolated=True)``).

Why: a crash in an FMU's native code takes its host process with it, and the FMUs' Python
code stays in the ``sys.modules`` of the process that loaded them. Run in a child, the FMUs
never load in the caller's process: the child (a fresh Python interpreter, so it shares no
state with the caller, notebooks included) sends the :class:`~orchestrator.core.simulation.RunResult` back
through a pipe and exits.

What comes back is what :func:`~orchestrator.core.simulation.simulate` gives in-process: the same
``RunResult`` (a failed simulation too), the same :class:`~orchestrator.core.errors.UserError` for
bad input, :class:`~orchestrator.core.errors.RunInterrupted` with the partial result for Ctrl-C.
A child that dies without a result (a crash in native code, killed) raises a
:class:`~orchestrator.core.errors.SimulationError` naming its exit status or signal.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import subprocess
import sys

from orchestrator.core.errors import RunInterrupted, SimulationError

__all__ = ["run_isolated"]

# How long the caller waits, after Ctrl-C, for the child to send what it recorded.
INTERRUPT_GRACE_S = 60.0
_HEADER = struct.Struct("!Q")


def _send(fd: int, message) -> None:
    data = pickle.dumps(message)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view) :]


def _read_exact(f, n: int) -> bytes | None:
    data = f.read(n)
    return data if data is not None and len(data) == n else None


def _child_main() -> None:
    """The child process (``python -c ...``, argument: the result pipe's descriptor): reads
    ``(spec, with_progress)`` from stdin, runs, sends the outcome and returns."""
    import faulthandler

    from orchestrator.core.interrupts import deferred
    from orchestrator.core.simulation import simulate

    faulthandler.enable()  # a crash in native code says so on the child's stderr
    fd = int(sys.argv[1])
    spec, with_progress = pickle.load(sys.stdin.buffer)
    progress = (lambda k, n, t: _send(fd, ("progress", k, n, t))) if with_progress else None
    try:
        with deferred():  # the caller's Ctrl-C, passed on, is acted on between steps
            message = ("result", simulate(spec, progress=progress))
    except RunInterrupted as exc:
        message = ("interrupted", exc.result)
    except BaseException as exc:  # noqa: BLE001 - bad input and everything else go back to the caller
        message = ("raise", exc)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the message short
    try:
        try:
            _send(fd, message)
        except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
            _send(fd, ("raise", RuntimeError(f"{type(message[1]).__name__}: {message[1]} ({exc})")))
    finally:
        sys.stdout.flush()
        sys.stderr.flush()


def _died(proc: subprocess.Popen) -> SimulationError:
    code = proc.returncode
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


def run_isolated(spec, progress=None):
    """:func:`orchestrator.core.simulation.simulate` ``(spec)`` in a child process (module
    docstring); ``progress(k, n, t)`` is called here, with the child's progress.

    The child is a fresh ``python`` started with :mod:`subprocess` (not multiprocessing, whose
    ``spawn`` re-imports the caller's main script: a script without an ``if __name__ ==
    "__main__"`` guard would fail), with this process's ``sys.path``."""
    read_fd, write_fd = os.pipe()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([p or os.getcwd() for p in sys.path]))
    try:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from orchestrator.core.isolation import _child_main; _child_main()",
                str(write_fd),
            ],
            stdin=subprocess.PIPE,
            pass_fds=(write_fd,),
            env=env,
            # its own session: a terminal's Ctrl-C reaches this process only, which passes one on
            # (two in a row would stop the child at once, wherever it is)
            start_new_session=True,
        )
    finally:
        os.close(write_fd)
    message = None
    with os.fdopen(read_fd, "rb") as reader:
        try:
            proc.stdin.write(pickle.dumps((spec, progress is not None)))
            proc.stdin.close()
        except BrokenPipeError:
            pass  # the child died at once: reported below
        try:
            try:
                message = _receive(reader, progress)
            except KeyboardInterrupt:
                # Ctrl-C in a terminal reached the child too; from a notebook it did not: pass
                # it on, then wait for what the child recorded
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                message = _receive(reader, None)
                if message is None or message[0] != "interrupted":
                    raise
        finally:
            try:
                proc.wait(timeout=INTERRUPT_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    if message is None:
        raise _died(proc)
    kind, payload = message
    if kind == "result":
        return payload
    if kind == "interrupted":
        raise RunInterrupted(payload)
    raise payload


def _receive(reader, progress):
    """The child's final message (progress messages on the way go to ``progress``); ``None`` if
    the child died before sending it."""
    while True:
        header = _read_exact(reader, _HEADER.size)
        if header is None:
            return None
        data = _read_exact(reader, _HEADER.unpack(header)[0])
        if data is None:
            return None
        message = pickle.loads(data)
        if message[0] == "progress":
            if progress is not None:
                progress(*message[1:])
            continue
        return message
