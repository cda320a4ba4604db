"""The ``iwm-cosim`` command (the command-line contract of docs/design.md, section 9).

Exit codes: 0 success, 2 user error (bad input, named in one line on stderr), 1 failed
simulation, 130 interrupted (Ctrl-C or SIGTERM; what was recorded is written). With ``--json`` a
reporting command prints exactly one JSON object on stdout; progress, FMU warnings and errors go
to stderr. Python-level prints of in-process FMUs are sent to stderr too, so stdout stays clean.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import logging
import math
import os
import signal
import sys
from collections.abc import Callable

from orchestrator.core import interrupts
from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.errors import SimulationError, UserError, one_line

__all__ = ["main", "build_parser"]

PROG = "iwm-cosim"


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so ``main`` returns the exit code."""

    def error(self, message):
        raise UserError(f"{self.prog}: {message}")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="FMI co-simulation of the electromechanical coupling in in-wheel-motor EVs.",
        epilog="Exit codes: 0 ok, 1 failed simulation, 2 bad input, 130 interrupted.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log FMU messages (stderr)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    def ssp_arg(p):
        p.add_argument(
            "ssp",
            nargs="?",
            default=None,
            metavar="SSP",
            help="SSP archive, folder or .ssd (default: $IWM_COSIM_SSP, else build/ssp/IwmEv.ssp in "
            "the working folder, else the one built in the project folder)",
        )

    def sim_args(p):
        p.add_argument(
            "--stop-time",
            type=_positive_float,
            metavar="T",
            help="stop time in s (default: the scenario's duration)",
        )
        p.add_argument(
            "--step", type=_positive_float, metavar="H", help="macro step in s (default: the SSP's)"
        )
        p.add_argument(
            "--algorithm",
            choices=tuple(ALGORITHMS),
            default="gauss-seidel",
            help="master algorithm: gauss-seidel (default; in the SSD's execution order), jacobi "
            "(libcosim's, the container FMU's) or jacobi-ordered (OMSimulator's wc master)",
        )
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="COMP.PARAM=VALUE",
            help="override a parameter (repeatable)",
        )

    def case_args(p, scenario_default: str | None = None, overrides: bool = True):
        """--variant, --scenario and (unless sim_args adds it) --set: which case of the SSP."""
        p.add_argument(
            "--variant", default=None, metavar="NAME", help="SSD variant NAME.ssd (default SystemStructure)"
        )
        if scenario_default is None:
            p.add_argument(
                "--scenario", metavar="NAME", help="scenario parameter set (see `iwm-cosim scenarios`)"
            )
        else:
            p.add_argument(
                "--scenario",
                default=scenario_default,
                metavar="NAME",
                help=f"scenario (default {scenario_default})",
            )
        if overrides:
            p.add_argument(
                "--set",
                action="append",
                default=[],
                metavar="COMP.PARAM=VALUE",
                help="override a parameter (repeatable)",
            )

    p = sub.add_parser(
        "run", help="run one scenario of one variant", description="Run one scenario of one SSP variant."
    )
    ssp_arg(p)
    case_args(p, overrides=False)
    sim_args(p)
    p.add_argument("--no-emc", action="store_true", help="feed the UEF back as zero (EMC neglected)")
    p.add_argument(
        "--coupling",
        choices=("jacobian", "zoh"),
        default="jacobian",
        help="UEF coupling: interface Jacobian (default) or plain zero-order hold (k_uef held at 0)",
    )
    p.add_argument(
        "--record",
        metavar="SIGNALS",
        help="comma-separated instance.variable list (default: the metric signals)",
    )
    p.add_argument(
        "--interval",
        type=_positive_float,
        metavar="S",
        help="recording interval in s (default: the macro step)",
    )
    p.add_argument(
        "--out", metavar="DIR", help="write recording (Parquet, CSV), metrics JSON and PNG traces here"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_run, steps_fmus=True, plots=True)

    p = sub.add_parser(
        "compare",
        help="run a scenario over variants and EMC on/off",
        description="Compare variants (and EMC on/off) on one scenario.",
    )
    ssp_arg(p)
    p.add_argument("--scenario", required=True, metavar="NAME")
    p.add_argument("--variants", metavar="A,B,...", help="variants to compare (default: all in the SSP)")
    p.add_argument(
        "--emc", choices=("both", "on", "off"), default="on", help="EMC on, off or both (default on)"
    )
    sim_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_compare, steps_fmus=True)

    p = sub.add_parser(
        "export",
        help="write one variant and scenario as a single-system SSP for other tools",
        description="Write a ready-to-run single-system SSP (SystemStructure.ssd, the FMUs it "
        "needs, the variant's bindings, the scenario and the overrides applied) that libcosim, "
        "Ecos and fmpy run (README, 'Using the SSP in other tools').",
    )
    ssp_arg(p)
    case_args(p)
    p.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "validate",
        help="validate SSP archives/folders and FMUs",
        description="Validate SSPs (every SSD/SSV against the SSP 1.0 schemas, every variant "
        "resolved against its FMUs) and FMUs.",
    )
    p.add_argument("paths", nargs="+", metavar="SSP_OR_FMU")
    p.add_argument(
        "--strict",
        action="store_true",
        help="treat warnings (fmpy findings the orchestrator runs with, e.g. a stock pythonfmu FMU's "
        "missing InitialUnknowns) as errors",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser(
        "scenarios", help="list the scenario parameter sets", description="List the scenarios of an SSP."
    )
    ssp_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser(
        "container",
        help="the whole coupled system as one FMU (fmu-manipulation-toolbox)",
        description="Build one FMI 2.0 co-simulation FMU holding every component of an SSP variant, "
        "wired as the SSD, with the variant's parameter bindings, a scenario and --set overrides as "
        "start values, and the vehicle's, the UEFs' and the controller's forces as outputs.",
    )
    ssp_arg(p)
    case_args(p, "const_20")
    p.add_argument(
        "--step", type=_positive_float, metavar="H", help="internal step in s (default: the SSP's)"
    )
    p.add_argument(
        "--stop-time", type=_positive_float, metavar="T", help="default stop time (default: the scenario's)"
    )
    p.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU to write")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_container)

    p = sub.add_parser(
        "convergence",
        help="the co-simulation's error against the monolithic reference",
        description="Run the co-simulation at H, H/2, H/4 (H the default macro step) under every "
        "master algorithm with the interface-Jacobian and the plain zero-order-hold coupling, and "
        "the monolithic reference; report each metric's relative error.",
    )
    ssp_arg(p)
    case_args(p, "const_20")
    p.add_argument(
        "--steps",
        metavar="H1,H2,...",
        help="macro steps in s (default H, H/2, H/4 of the SSP's default step)",
    )
    p.add_argument(
        "--algorithms",
        metavar="A,B,...",
        help=f"master algorithms (default all: {','.join(ALGORITHMS)})",
    )
    p.add_argument(
        "--couplings", metavar="C,...", help="UEF couplings (default jacobian,zoh)", default="jacobian,zoh"
    )
    p.add_argument(
        "--reference-step", type=_positive_float, metavar="S", help="reference step in s (default 1e-4)"
    )
    p.add_argument("--stop-time", type=_positive_float, metavar="T", help="stop time (default: scenario)")
    p.add_argument("--out", metavar="DIR", help="write convergence.json, convergence.csv and a PNG here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_convergence, steps_fmus=True, plots=True)

    p = sub.add_parser(
        "paper",
        help="the paper's study: tables, figures, findings",
        description="Run the paper's study from the SSP: the UEF characteristic; every scenario "
        "(constant 5-20 m/s, the acceleration and deceleration phases, the fishhook) passive with "
        "and without EMC, PID and DMPC with EMC (Figs. 4-12, 15-16, Tables 1-2 and a supplementary "
        "table). Writes report.md (every table, figure and finding), tables, findings and every "
        "recording.",
    )
    ssp_arg(p)
    p.add_argument("--out", metavar="DIR", default="results", help="output folder (default results)")
    p.add_argument("--quick", action="store_true", help="stop each run 1 s after its RMS window opens")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="parallel runs (default 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_paper, plots=True)

    p = sub.add_parser(
        "sweep",
        help="parameter sweep on Dask",
        description="Run the Cartesian product of a SPEC's [grid] (TOML or JSON; see "
        "orchestrator/core/sweep.py) on Dask and write one row of metrics per point.",
    )
    p.add_argument("spec", metavar="SPEC", help="sweep spec (.toml or .json)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: local)")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        metavar="N",
        help="local worker processes (default 2; at most one per run and per CPU core)",
    )
    p.add_argument("--out", metavar="DIR", help="write sweep.csv and sweep.json here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "uef",
        help="tabulate and plot the motor's UEF against eccentricity",
        description="Tabulate and plot the motor's UEF against eccentricity.",
    )
    p.add_argument("--out", metavar="DIR", default="results/uef", help="output folder (default results/uef)")
    p.add_argument("--json", action="store_true", help="print the table as one JSON object on stdout")
    p.set_defaults(func=cmd_uef, plots=True)
    return parser


# -- helpers -----------------------------------------------------------------------------------
def _emit(obj: dict) -> None:
    """``obj`` as one JSON line on stdout. If stdout cannot be written, :class:`_StdoutError`
    (``main`` ends the command with exit code 1); while an error is being reported (``main``'s
    except branches), that is said on stderr instead, and the error's exit code stands."""
    from orchestrator.core.jsonio import dumps

    reporting = sys.exc_info()[1] is not None
    text = dumps(obj) + "\n"
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except (_StdoutError, OSError, ValueError, AttributeError) as exc:
        reason = str(exc) if isinstance(exc, _StdoutError) else _stdout_reason(exc)
        if not reporting:
            raise _StdoutError(reason) from None
        _stdout_failed(reason)


# -- stdout that cannot be written (full, closed, a closed pipe) ---------------------------------
class _StdoutError(Exception):
    """stdout cannot be written; the message says why ("No space left on device", ...)."""


def _stdout_reason(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return "it is closed"  # ValueError: a closed file; AttributeError: no stdout (None)


class _Stdout:
    """The process's stdout, each write flushed at once, a failure raised as :class:`_StdoutError`:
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
            raise _StdoutError(_stdout_reason(exc)) from None
        return n

    def flush(self) -> None:
        try:
            if self._stream is not None:
                self._stream.flush()
        except (OSError, ValueError) as exc:
            raise _StdoutError(_stdout_reason(exc)) from None

    @property
    def closed(self) -> bool:
        return self._stream is None or self._stream.closed

    def __getattr__(self, name):  # fileno, isatty, encoding, buffer, ...
        stream = self.__dict__.get("_stream")
        if stream is None:
            raise AttributeError(name)
        return getattr(stream, name)


def _check_io(tmpdir: bool = True) -> None:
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


def _stdout_failed(reason: str) -> int:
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


def _say(command: str) -> Callable[[str], None]:
    """A note on stderr for ``command`` (a metric window that is not the scenario's, ...)."""
    return lambda text: print(f"{PROG} {command}: note: {text}", file=sys.stderr, flush=True)


def _signals(args) -> list[str] | None:
    record = getattr(args, "record", None)
    signals = None if record is None else [s.strip() for s in record.split(",") if s.strip()]
    if signals is not None and not signals:
        raise UserError(f"--record {record!r}: no signals given (expected INSTANCE.VARIABLE,...)")
    return signals


# -- commands ----------------------------------------------------------------------------------
def cmd_run(args) -> int:
    from orchestrator.core.errors import RunInterrupted
    from orchestrator.core.progress import Progress
    from orchestrator.study.console import metric_lines, window_line
    from orchestrator.study.outputs import out_dir, save_json, write_run
    from orchestrator.study.scenario_run import run

    out = out_dir(args.out) if args.out else None
    signals = _signals(args)
    progress = Progress("run")
    try:
        with contextlib.redirect_stdout(sys.stderr):
            result = run(
                args.ssp,
                variant=args.variant,
                scenario=args.scenario,
                overrides=args.set,
                stop_time=args.stop_time,
                step_size=args.step,
                algorithm=args.algorithm,
                emc=not args.no_emc,
                coupling=args.coupling,
                signals=signals,
                interval=args.interval,
                progress=progress,
            )
    except RunInterrupted as exc:
        result = exc.result
    finally:
        progress.close()
    summary = result.summary()
    code = {"ok": 0, "interrupted": 130}.get(result.status, 1)
    if out:
        progress.phase(f"writing the results to {out}")
        try:
            write_run(out, result, summary)
        except KeyboardInterrupt:  # the metrics must not say "ok" for results not all written
            summary.update(status="interrupted", error="interrupted while writing the results")
            with contextlib.suppress(UserError):
                save_json(out / "metrics.json", summary)
            print(f"{PROG} run: interrupted while writing to {out}; metrics.json says so", file=sys.stderr)
            return 130
    if args.json:
        _emit(summary)
    else:
        print(
            f"{result.variant} / {result.scenario or '(no scenario)'} / EMC {'on' if result.emc else 'off'}: "
            f"{result.status}, {result.steps} steps of {result.step_size:g} s in {result.wall_s:.2f} s"
        )
        print(window_line(result))
        print("\n".join(metric_lines(result.metrics)))
    if result.window_note:
        _say("run")(result.window_note)
    if code == 130:
        t = getattr(result.exception, "time", None)
        at = f" at t={t:.6g} s" if t is not None else ""
        print(f"{PROG} run: interrupted{at}; what was recorded is kept", file=sys.stderr)
    elif code:
        print(f"{PROG} run: simulation failed: {one_line(result.error)}", file=sys.stderr)
    return code


def cmd_compare(args) -> int:
    from orchestrator.core.progress import Progress
    from orchestrator.study.compare import compare
    from orchestrator.study.console import compare_lines

    variants = [v.strip() for v in args.variants.split(",") if v.strip()] if args.variants else None
    with contextlib.redirect_stdout(sys.stderr):
        report = compare(
            args.ssp,
            scenario=args.scenario,
            variants=variants,
            emc=args.emc,
            overrides=args.set,
            progress=Progress,
            note=_say("compare"),
            stop_time=args.stop_time,
            step_size=args.step,
            algorithm=args.algorithm,
        )
    if args.json:
        _emit(report)
    else:
        print("\n".join(compare_lines(report)))
    failed = [r for r in report["runs"] if r["status"] != "ok"]
    for r in failed:
        print(
            f"{PROG} compare: {r['variant']} EMC {'on' if r['emc'] else 'off'} failed: {r.get('error')}",
            file=sys.stderr,
        )
    return 1 if failed else 0


def _names(text: str, allowed, option: str) -> tuple[str, ...]:
    """A comma-separated list of names from ``allowed`` (a :class:`UserError` naming ``option``)."""
    names = tuple(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    unknown = [n for n in names if n not in allowed]
    if unknown or not names:
        raise UserError(f"{option}: unknown {unknown or 'empty list'}; choose from {', '.join(allowed)}")
    return names


def cmd_convergence(args) -> int:
    from orchestrator.core.progress import Progress
    from orchestrator.study.console import convergence_lines
    from orchestrator.study.convergence import REFERENCE_STEP, convergence
    from orchestrator.study.outputs import out_dir, write_convergence

    out = out_dir(args.out) if args.out else None
    steps = None
    if args.steps:
        try:
            steps = [_positive_float(x.strip()) for x in args.steps.split(",") if x.strip()]
        except argparse.ArgumentTypeError as exc:
            raise UserError(f"--steps: {exc}") from None
    algorithms = _names(args.algorithms, ALGORITHMS, "--algorithms") if args.algorithms else tuple(ALGORITHMS)
    couplings = _names(args.couplings, ("jacobian", "zoh"), "--couplings")
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    bars: list[Progress] = []

    def progress(label: str) -> Progress:
        for done in bars:
            done.close()
        bars.append(Progress(f"  {label}"))
        return bars[-1]

    try:
        with contextlib.redirect_stdout(sys.stderr):
            study = convergence(
                args.ssp,
                variant=args.variant,
                scenario=args.scenario,
                overrides=args.set,
                stop_time=args.stop_time,
                steps=steps,
                algorithms=algorithms,
                couplings=couplings,
                reference_step=args.reference_step or REFERENCE_STEP,
                log=log,
                progress=progress,
            )
    finally:
        for done in bars:
            done.close()
    report = study | {"status": "ok"}
    if out:
        write_convergence(out, report)
    if args.json:
        _emit(report)
    else:
        print("\n".join(convergence_lines(report)))
    return 0


def cmd_paper(args) -> int:
    from orchestrator.study.outputs import out_dir
    from orchestrator.study.paper.jobs import paper_study

    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be at least 1")
    out_dir(args.out)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    with contextlib.redirect_stdout(sys.stderr):
        report = paper_study(args.ssp, args.out, quick=args.quick, workers=args.workers, log=log)
    markdown = report.pop("markdown")
    if args.json:
        _emit(report)
    else:
        print(markdown)
        print(f"\nwrote {args.out}/ (report.md, tables.md, tables.json, findings.md, figures, runs/)")
    failed = [k for k, r in report["runs"].items() if r["status"] != "ok"]
    for k in failed:
        print(f"{PROG} paper: {k} failed: {report['runs'][k]['error']}", file=sys.stderr)
    return 1 if failed else 0


def cmd_sweep(args) -> int:
    import pandas as pd

    from orchestrator.core.sweep import count_runs, local_workers, read_spec, sweep
    from orchestrator.study.metrics import METRIC_UNITS
    from orchestrator.study.outputs import out_dir, save_json

    spec = read_spec(args.spec)  # at most MAX_RUNS runs
    workers = args.workers
    if args.scheduler is None:
        workers, note = local_workers(args.workers, count_runs(spec))
        if note:
            print(f"{PROG} sweep: note: {note}", file=sys.stderr, flush=True)
    out = out_dir(args.out) if args.out else None

    def progress(done, total, point):
        print(f"sweep: {done}/{total} {point['values']} emc={point['emc']}", file=sys.stderr, flush=True)

    rows, interrupted = None, False
    try:
        with contextlib.redirect_stdout(sys.stderr):
            rows = sweep(
                spec,
                scheduler=args.scheduler,
                workers=workers,
                progress=progress,
                out_csv=out / "sweep.csv" if out else None,
            )
    except KeyboardInterrupt:
        interrupted = True
    if interrupted:
        where = f"; the finished points are in {out / 'sweep.csv'}" if out else ""
        if out and (out / "sweep.csv").exists():  # not before the first point was set off
            rows = pd.read_csv(out / "sweep.csv").to_dict("records")
            save_json(out / "sweep.json", {"spec": spec.path, "points": rows, "status": "interrupted"})
        print(f"{PROG} sweep: interrupted{where}", file=sys.stderr)
        if args.json:
            _emit({"spec": spec.path, "points": rows or [], "status": "interrupted"})
        return 130
    failed = [r for r in rows if r["status"] != "ok"]
    report = {
        "spec": spec.path,
        "points": rows,
        "units": {k: METRIC_UNITS[k] for k in (rows[0] if rows else {}) if k in METRIC_UNITS},
        "status": "ok" if not failed else "failed",
    }
    if out:
        save_json(out / "sweep.json", report)
    if args.json:
        _emit(report)
    else:
        print(pd.DataFrame(rows).to_string(index=False))
    for r in failed:
        print(f"{PROG} sweep: point failed: {r.get('error')}", file=sys.stderr)
    return 1 if failed else 0


def cmd_export(args) -> int:
    from orchestrator.core.export import export

    with contextlib.redirect_stdout(sys.stderr):
        summary = export(
            args.ssp,
            args.out,
            variant=args.variant,
            scenario=args.scenario,
            overrides=args.set,
            note=_say("export"),
        )
    if args.json:
        _emit(summary | {"status": "ok"})
    else:
        print(
            f"wrote {summary['out']}: {summary['variant']} / {summary['scenario'] or '(no scenario)'}, "
            f"{summary['stop_time']:g} s at {summary['step_size']:g} s"
        )
    return 0


def cmd_validate(args) -> int:
    from orchestrator.core.validate import validate

    reports = [validate(path, strict=args.strict) for path in args.paths]
    bad = [r for r in reports if not r.ok]
    if args.json:
        _emit({"results": [r.to_json() for r in reports], "status": "ok" if not bad else "invalid"})
    else:
        for r in reports:
            if r.ok:
                extra = f"; variants: {', '.join(r.variants)}" if r.variants else ""
                warned = f"; {len(r.warnings)} warning(s)" if r.warnings else ""
                print(f"ok: {r.path} ({len(r.checked)} file(s) valid{extra}{warned})")
    for r in reports:
        for w in r.warnings:
            print(f"{PROG} validate: warning: {w}", file=sys.stderr)
        for e in r.errors:
            print(f"{PROG} validate: {e}", file=sys.stderr)
    return 2 if bad else 0


def cmd_container(args) -> int:
    from orchestrator.core.container import build_container

    info = build_container(
        args.ssp,
        out=args.out,
        variant=args.variant,
        scenario=args.scenario,
        overrides=args.set,
        step_size=args.step,
        stop_time=args.stop_time,
    )
    if args.json:
        _emit({"status": "ok", **info.summary()})
    else:
        print(
            f"wrote {info.path}: {info.variant} / {info.scenario}, step {info.step_size:g} s, "
            f"stop time {info.stop_time:g} s, {len(info.outputs)} outputs, {info.links} links, "
            f"{len(info.start_values)} start values"
        )
    return 0


def cmd_scenarios(args) -> int:
    from orchestrator.study.console import scenario_lines
    from orchestrator.study.scenarios import describe_scenarios

    rows = describe_scenarios(args.ssp)
    if args.json:
        _emit({"scenarios": rows, "status": "ok"})
    else:
        print("\n".join(scenario_lines(rows)))
    return 0


def cmd_uef(args) -> int:
    from orchestrator.study import characteristic
    from orchestrator.study.outputs import out_dir

    out = out_dir(args.out)
    try:
        with contextlib.redirect_stdout(sys.stderr if args.json else sys.stdout):
            table = characteristic.run(out)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None
    if args.json:
        _emit({"status": "ok", "units": table.attrs.get("units", {}), "rows": table.to_dict("records")})
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


class _Formatter(logging.Formatter):
    """The tool's own log lines as ``iwm-cosim: message``; a library's (Dask's, fmpy's) carry its
    logger name and level instead, so they are not mistaken for the tool's."""

    def format(self, record: logging.LogRecord) -> str:
        message = record.getMessage()
        if record.name == "root" or record.name.split(".")[0] == "orchestrator":
            return f"{PROG}: {message}"
        return f"{record.name} {record.levelname}: {message}"


# -- entry point -------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    wants_json = "--json" in (sys.argv[1:] if argv is None else argv)
    interrupts.reset()
    try:
        _check_io(tmpdir=False)  # before --help writes to stdout
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return int(exc.code or 0) if isinstance(exc.code, int) else 0
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_Formatter())
        logging.basicConfig(
            level=logging.DEBUG if args.verbose else logging.WARNING, handlers=[handler], force=True
        )
        _check_io()  # io limits (tests/test_io_limits.py): TMPDIR usable, stdout failures caught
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
            _emit({"status": "error", "error": message})
        return 2
    except SimulationError as exc:
        print(f"{PROG}: simulation failed: {exc}", file=sys.stderr)
        if wants_json:
            _emit({"status": "failed", "error": str(exc)})
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - never a bare traceback
        if isinstance(exc, _StdoutError):  # full or closed: what --out holds is kept
            return _stdout_failed(str(exc))
        print(f"{PROG}: internal error: {type(exc).__name__}: {exc}".splitlines()[0], file=sys.stderr)
        if wants_json:
            _emit({"status": "failed", "error": f"internal error: {type(exc).__name__}: {exc}"})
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


if __name__ == "__main__":
    entry()
