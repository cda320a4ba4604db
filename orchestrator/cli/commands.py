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


def cmd_run(args) -> int:
    from orchestrator.core.errors import RunInterrupted
    from orchestrator.core.files import out_dir
    from orchestrator.core.jsonio import save_json
    from orchestrator.core.progress import Progress
    from orchestrator.core.simulation import simulate
    from orchestrator.study.console import metric_lines, window_line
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
        print(
            f"{result.variant} / {result.scenario or '(no scenario)'} / EMC {'on' if result.emc else 'off'}: "
            f"{result.status}, {result.steps} steps of {result.step_size:g} s in {result.wall_s:.2f} s"
        )
        print(window_line(result))
        print("\n".join(metric_lines(result.metrics)))
    if result.window_note:
        say("run")(result.window_note)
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
            note=say("compare"),
            stop_time=args.stop_time,
            step_size=args.step,
            algorithm=args.algorithm,
        )
    if args.json:
        emit(report)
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
    from orchestrator.core.sweep import count_runs, local_workers, read_spec, sweep
    from orchestrator.study.metrics import METRIC_UNITS
    from orchestrator.study.scenario_run import ScenarioRun

    spec = read_spec(args.spec, ScenarioRun)  # at most MAX_RUNS runs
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
            emit({"spec": spec.path, "points": rows or [], "status": "interrupted"})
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
