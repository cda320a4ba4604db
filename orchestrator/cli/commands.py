"""The commands of ``iwm-cosim``: each ``cmd_<name>(args)`` returns its exit code (see the
package's docstring); the study's modules are imported where a command needs them, so that
``--help`` and ``validate`` start fast."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys

from orchestrator.cli.terminal import PROG, emit, say
from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.errors import UserError, one_line


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _signals(args) -> list[str] | None:
    record = getattr(args, "record", None)
    signals = None if record is None else [s.strip() for s in record.split(",") if s.strip()]
    if signals is not None and not signals:
        raise UserError(f"--record {record!r}: no signals given (expected INSTANCE.VARIABLE,...)")
    return signals


# ScenarioRun field -> the argument that gives it, for the commands that have it
_SPEC_ARGS = {
    "ssp": "ssp",
    "variant": "variant",
    "scenario": "scenario",
    "overrides": "set",
    "stop_time": "stop_time",
    "step_size": "step",
    "algorithm": "algorithm",
    "coupling": "coupling",
    "interval": "interval",
    "realtime": "realtime",
    "realtime_strict": "realtime_strict",
    "stream": "stream",
}


def run_spec(args):
    """The :class:`~orchestrator.study.scenario_run.ScenarioRun` of a command's arguments (the
    options it has; the others keep the spec's defaults): built here once, checked where it is
    made."""
    from orchestrator.study.scenario_run import ScenarioRun

    given = {field: getattr(args, name) for field, name in _SPEC_ARGS.items() if hasattr(args, name)}
    if hasattr(args, "no_emc"):
        given["emc"] = not args.no_emc
    if hasattr(args, "record"):
        given["signals"] = _signals(args)
    return ScenarioRun(**given)


def rerun_command(record: dict) -> str:
    """The ``iwm-cosim run`` command line that repeats the run a result's provenance (``record``)
    describes: its SSP by absolute path, every option the run used spelled out."""
    import shlex

    spec = record["spec"]
    words = [PROG, "run", spec["ssp"], "--variant", spec["variant"]]
    if spec.get("scenario"):
        words += ["--scenario", spec["scenario"]]
    for text in spec.get("overrides") or ():
        words += ["--set", text]
    words += ["--stop-time", repr(spec["stop_time"]), "--step", repr(spec["step_size"])]
    words += ["--algorithm", spec["algorithm"]]
    if spec.get("emc") is False:
        words.append("--no-emc")
    if spec.get("coupling", "jacobian") != "jacobian":
        words += ["--coupling", spec["coupling"]]
    if spec.get("signals"):
        words += ["--record", ",".join(spec["signals"])]
    if spec.get("interval") is not None:
        words += ["--interval", repr(spec["interval"])]
    # --realtime, --realtime-strict and --stream are left out: pacing and streaming change no
    # number of a run (the same recording and metrics, bit for bit), and a repeat need not wait
    # for the wall clock nor send to a receiver that may be gone
    return shlex.join(words)


def cmd_run(args) -> int:
    from orchestrator.core.errors import RunInterrupted
    from orchestrator.core.files import out_dir
    from orchestrator.core.jsonio import save_json
    from orchestrator.core.progress import Progress
    from orchestrator.core.simulation import simulate
    from orchestrator.study.console import metric_lines, run_lines, window_line
    from orchestrator.study.outputs import write_run

    spec = run_spec(args)
    out = out_dir(args.out) if args.out else None
    progress = Progress("run")
    try:
        with contextlib.redirect_stdout(sys.stderr):
            result = simulate(spec, progress=progress)
    except RunInterrupted as exc:
        result = exc.result
    finally:
        progress.close()
    summary = result.summary()
    if summary.get("provenance"):
        summary["provenance"]["command"] = rerun_command(summary["provenance"])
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
        emit(summary)
    else:
        print("\n".join(run_lines(result)))
        print(window_line(result))
        print("\n".join(metric_lines(result.metrics)))
    if out:
        print(f"wrote {out}/ (metrics.json, recording.parquet, recording.csv, traces.png)", file=sys.stderr)
    if result.window_note:
        say("run")(result.window_note)
    if result.realtime is not None:
        from orchestrator.core.realtime import summary_line

        print(f"{PROG} run: {summary_line(result.realtime)}", file=sys.stderr)
    if result.stream is not None:
        s = result.stream
        print(
            f"{PROG} run: streamed {s['sent']} datagrams to {s['url']} ({s['address']}; "
            f"{s['errors']} send errors)",
            file=sys.stderr,
        )
    if code == 130:
        t = getattr(result.exception, "time", None)
        at = f" at t={t:.6g} s" if t is not None else ""
        print(f"{PROG} run: interrupted{at}; what was recorded is kept", file=sys.stderr)
    elif code:
        print(f"{PROG} run: simulation failed: {one_line(result.error)}", file=sys.stderr)
    return code


def cmd_compare(args) -> int:
    from orchestrator.core.files import out_dir
    from orchestrator.core.progress import Progress
    from orchestrator.study.compare import compare
    from orchestrator.study.console import compare_lines
    from orchestrator.study.outputs import write_compare

    variants = [v.strip() for v in args.variants.split(",") if v.strip()] if args.variants else None
    out = out_dir(args.out) if args.out else None
    recordings = {}
    with contextlib.redirect_stdout(sys.stderr):
        report = compare(
            args.ssp,
            scenario=args.scenario,
            variants=variants,
            emc=args.emc,
            overrides=args.set,
            progress=Progress,
            note=say("compare"),
            stop_time=args.stop_time,
            step_size=args.step,
            algorithm=args.algorithm,
            recordings=recordings,
        )
    written = write_compare(out, report, recordings, overrides=args.set) if out else []
    if args.json:
        emit(report)
    else:
        print("\n".join(compare_lines(report)))
    if out:
        print(f"wrote {out}/ ({', '.join(written)})", file=sys.stderr)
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
    from orchestrator.core.files import out_dir
    from orchestrator.core.progress import Progress
    from orchestrator.study.console import convergence_lines
    from orchestrator.study.convergence import REFERENCE_STEP, convergence
    from orchestrator.study.outputs import write_convergence

    out = out_dir(args.out) if args.out else None
    steps = None
    if args.steps:
        try:
            steps = [positive_float(x.strip()) for x in args.steps.split(",") if x.strip()]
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
        emit(report)
    else:
        print("\n".join(convergence_lines(report)))
    return 0


def cmd_paper(args) -> int:
    from orchestrator.core.files import out_dir
    from orchestrator.study.paper.jobs import paper_study

    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be at least 1")
    out_dir(args.out)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    with contextlib.redirect_stdout(sys.stderr):
        report = paper_study(args.ssp, args.out, quick=args.quick, workers=args.workers, log=log)
    markdown = report.pop("markdown")
    if args.json:
        emit(report)
    else:
        print(markdown)
        print(f"\nwrote {args.out}/ (report.md, tables.md, tables.json, findings.md, figures, runs/)")
    failed = [k for k, r in report["runs"].items() if r["status"] != "ok"]
    for k in failed:
        print(f"{PROG} paper: {k} failed: {report['runs'][k]['error']}", file=sys.stderr)
    return 1 if failed else 0


def cmd_sweep(args) -> int:
    import pandas as pd

    from orchestrator.core.files import out_dir
    from orchestrator.core.jsonio import save_json
    from orchestrator.core.sweep import count_runs, local_workers, read_spec, sweep, sweep_provenance
    from orchestrator.study.metrics import METRIC_UNITS
    from orchestrator.study.scenario_run import ScenarioRun

    spec = read_spec(args.spec, ScenarioRun)  # at most MAX_RUNS runs
    workers = args.workers
    if args.scheduler is None:
        workers, note = local_workers(args.workers, count_runs(spec))
        if note:
            print(f"{PROG} sweep: note: {note}", file=sys.stderr, flush=True)
    out = out_dir(args.out) if args.out else None
    record = sweep_provenance(spec)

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
            save_json(
                out / "sweep.json",
                {"spec": spec.path, "provenance": record, "points": rows, "status": "interrupted"},
            )
        print(f"{PROG} sweep: interrupted{where}", file=sys.stderr)
        if args.json:
            emit({"spec": spec.path, "provenance": record, "points": rows or [], "status": "interrupted"})
        return 130
    failed = [r for r in rows if r["status"] != "ok"]
    report = {
        "spec": spec.path,
        "provenance": record,
        "points": rows,
        "units": dict(METRIC_UNITS),
        "status": "ok" if not failed else "failed",
    }
    if out:
        written = ["sweep.csv", "sweep.json"]
        try:
            (out / "sweep.png").unlink(missing_ok=True)
            if any(r["status"] == "ok" for r in rows):
                from orchestrator.study.plots import plot_sweep

                plot_sweep(rows, list(spec.grid), METRIC_UNITS, out / "sweep.png", design=spec.design)
                written.append("sweep.png")
        except OSError as exc:
            raise UserError(f"--out {out}: cannot write results: {exc}") from None
        save_json(out / "sweep.json", report)
        print(f"wrote {out}/ ({', '.join(written)})", file=sys.stderr)
    if args.json:
        emit(report)
    else:
        print(pd.DataFrame(rows).to_string(index=False))
    for r in failed:
        print(f"{PROG} sweep: point failed: {r.get('error')}", file=sys.stderr)
    return 1 if failed else 0


def cmd_export(args) -> int:
    from orchestrator.core.export import export

    with contextlib.redirect_stdout(sys.stderr):
        summary = export(run_spec(args), args.out, note=say("export"))
    if args.json:
        emit(summary | {"status": "ok"})
    else:
        print(
            f"wrote {summary['out']}: {summary['variant']} / {summary['scenario'] or '(no scenario)'}, "
            f"{summary['stop_time']:g} s at {summary['step_size']:g} s"
        )
    return 0


def cmd_validate(args) -> int:
    from orchestrator.core.validate import validate
    from orchestrator.study.scenario_run import ScenarioRun

    reports = [validate(path, strict=args.strict, spec=ScenarioRun()) for path in args.paths]
    bad = [r for r in reports if not r.ok]
    if args.json:
        emit({"results": [r.to_json() for r in reports], "status": "ok" if not bad else "invalid"})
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
    from orchestrator.study.system_fmu import build

    info = build(run_spec(args), args.out)
    if args.json:
        emit({"status": "ok", **info.summary()})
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
        emit({"scenarios": rows, "status": "ok"})
    else:
        print("\n".join(scenario_lines(rows)))
    return 0


def cmd_uef(args) -> int:
    from orchestrator.core.files import out_dir
    from orchestrator.study import characteristic

    out = out_dir(args.out)
    try:
        with contextlib.redirect_stdout(sys.stderr if args.json else sys.stdout):
            table = characteristic.run(out)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None
    if args.json:
        emit({"status": "ok", "units": table.attrs.get("units", {}), "rows": table.to_dict("records")})
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


PARAMS_WIDTH = 100  # columns of `params`' text output (a description is cut to fit)


def _names_an_ssp(text: str) -> bool:
    """``params``' rule for its one positional argument: a path (an existing file or folder, a
    name ending in .ssp or .ssd, or holding a path separator) is the SSP, else the component."""
    import os
    from pathlib import Path

    return "/" in text or os.sep in text or text.lower().endswith((".ssp", ".ssd")) or Path(text).exists()


def _shown(value, unit: str = "") -> str:
    """A parameter's value as text, with its unit (a dimensionless ``1`` left out)."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float):
        text = f"{value:.10g}"
    else:
        text = "-" if value is None else str(value)
    return f"{text} {unit}" if unit and unit != "1" else text


def _source_shown(source: str) -> str:
    """Where a value comes from, short: ``--set``, a file's name (``X.ssd (inline)`` for the
    parameters an SSD gives inline), ``FMU default``."""
    if source.startswith("--set "):
        return "--set"
    file, inline, _ = source.partition(" (inline parameters of ")
    return file.rsplit("/", 1)[-1] + (" (inline)" if inline else "")


def _param_line(head: str, row: dict) -> str:
    """``head`` (name, value, source), then the default if the value differs, the declared range
    and the description, cut with an ellipsis at :data:`PARAMS_WIDTH` columns."""
    tail = []
    if row["default"] != row["value"]:
        tail.append(f"(default {_shown(row['default'], row['unit'])})")
    if row["min"] is not None and row["max"] is not None:
        tail.append(f"[{_shown(row['min'])}, {_shown(row['max'])}]")
    elif row["min"] is not None:
        tail.append(f"≥ {_shown(row['min'])}")
    elif row["max"] is not None:
        tail.append(f"≤ {_shown(row['max'])}")
    text = " ".join(tail + [row["description"]]).strip()
    room = max(PARAMS_WIDTH - len(head) - 2, 12)
    if len(text) > room:
        text = text[: room - 1].rstrip() + "…"
    return f"{head}  {text}".rstrip()


def _param_lines(report: dict) -> list[str]:
    rows = report["parameters"]
    comps = report["components"]
    lines = [
        f"{report['variant']} / {report['scenario'] or '(no scenario)'}: {len(rows)} parameters of "
        f"{len(comps)} component{'s' if len(comps) != 1 else ''}",
        "(value, where it comes from, the FMU's declared range: FMI's min and max include their ends,",
        " which a model may still refuse, e.g. a control period of 0)",
    ]
    for comp in comps:
        lines += ["", f"{comp['component']} ({comp['fmu'].rsplit('/', 1)[-1]})"]
        cells = [
            (r, r["name"], _shown(r["value"], r["unit"]), _source_shown(r["source"]))
            for r in rows
            if r["component"] == comp["component"]
        ]
        if not cells:
            lines.append("  (no parameters)")
        caps = ((1, 24), (2, 18), (3, 20))  # a longer cell pushes its line on, nothing is cut
        widths = [min(max((len(cell[i]) for cell in cells), default=0), cap) for i, cap in caps]
        for row, name, value, source in cells:
            head = f"  {name:<{widths[0]}}  {value:<{widths[1]}}  {source:<{widths[2]}}"
            lines.append(_param_line(head, row))
    return lines


def cmd_params(args) -> int:
    from orchestrator.core.parameters import parameter_report

    if args.component is None and args.ssp is not None and not _names_an_ssp(args.ssp):
        args.component, args.ssp = args.ssp, None  # one argument, not a path: the component
    with contextlib.redirect_stdout(sys.stderr):
        report = parameter_report(run_spec(args), args.component)
    if args.json:
        emit(report | {"status": "ok"})
    else:
        print("\n".join(_param_lines(report)))
    return 0
