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
import tempfile
import time
from pathlib import Path

from .errors import SimulationError, UserError, one_line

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
        p.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), default="gauss-seidel")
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
    p.add_argument(
        "--variant", default=None, metavar="NAME", help="SSD variant NAME.ssd (default SystemStructure)"
    )
    p.add_argument("--scenario", metavar="NAME", help="scenario parameter set (see `iwm-cosim scenarios`)")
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
    p.set_defaults(func=cmd_run)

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
    p.set_defaults(func=cmd_compare)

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
        "convergence",
        help="the co-simulation's error against the monolithic reference",
        description="Run the co-simulation at H, H/2, H/4 (H the default macro step) with the "
        "interface-Jacobian and the plain zero-order-hold coupling, and the monolithic reference; "
        "report each metric's relative error.",
    )
    ssp_arg(p)
    p.add_argument(
        "--variant", default=None, metavar="NAME", help="SSD variant NAME.ssd (default SystemStructure)"
    )
    p.add_argument("--scenario", default="const_20", metavar="NAME", help="scenario (default const_20)")
    p.add_argument(
        "--steps",
        metavar="H1,H2,...",
        help="macro steps in s (default H, H/2, H/4 of the SSP's default step)",
    )
    p.add_argument(
        "--reference-step", type=_positive_float, metavar="S", help="reference step in s (default 1e-4)"
    )
    p.add_argument("--stop-time", type=_positive_float, metavar="T", help="stop time (default: scenario)")
    p.add_argument(
        "--set", action="append", default=[], metavar="COMP.PARAM=VALUE", help="override a parameter"
    )
    p.add_argument("--out", metavar="DIR", help="write convergence.json, convergence.csv and a PNG here")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_convergence)

    p = sub.add_parser(
        "paper",
        help="the paper's study: tables, figures, findings",
        description="Run the paper's study from the SSP: the UEF characteristic; constant 20 m/s "
        "with every variant, EMC on and off (Fig. 4, Table 2); the 0-5 m/s acceleration "
        "(Figs. 6-7, 15, Table 1). Writes tables, figures, findings and every recording.",
    )
    ssp_arg(p)
    p.add_argument("--out", metavar="DIR", default="results", help="output folder (default results)")
    p.add_argument("--quick", action="store_true", help="3 s of const_20 instead of 10 s")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="parallel runs (default 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_paper)

    p = sub.add_parser(
        "sweep",
        help="parameter sweep on Dask",
        description="Run the Cartesian product of a SPEC's [grid] (TOML or JSON; see "
        "orchestrator/sweep.py) on Dask and write one row of metrics per point.",
    )
    p.add_argument("spec", metavar="SPEC", help="sweep spec (.toml or .json)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: local)")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="local worker processes (default 2)")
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
    p.set_defaults(func=cmd_uef)
    return parser


# -- helpers -----------------------------------------------------------------------------------
def _emit(obj: dict) -> None:
    from .jsonio import dumps

    sys.stdout.write(dumps(obj) + "\n")
    sys.stdout.flush()


class _Progress:
    """A tqdm bar on a terminal; otherwise a line every 10 % (or every 10 s, whichever comes
    first) of runs of 1000 steps or more."""

    EVERY_S = 10.0

    def __init__(self, label: str):
        self.label = label
        self.bar = None
        self.tty = sys.stderr.isatty()
        self.start = time.perf_counter()
        self.last = self.start
        self.next_line = 10

    def __call__(self, k: int, n: int, t: float) -> None:
        if self.tty:
            if self.bar is None:
                from tqdm import tqdm

                self.bar = tqdm(total=n, desc=self.label, unit="step", file=sys.stderr, leave=False)
            self.bar.update(k - self.bar.n)
        elif n >= 1000 and (100 * k >= self.next_line * n or time.perf_counter() - self.last >= self.EVERY_S):
            self.last = time.perf_counter()
            print(
                f"{self.label}: {100 * k // n:3d} %  t={t:.4g} s  {k}/{n} steps  "
                f"{time.perf_counter() - self.start:.1f} s wall",
                file=sys.stderr,
                flush=True,
            )
            self.next_line = 100 * k // n // 10 * 10 + 10

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _run_one(args, *, variant, emc, label, overrides=None):
    from .runs import run

    record = getattr(args, "record", None)
    signals = None if record is None else [s.strip() for s in record.split(",") if s.strip()]
    if signals is not None and not signals:
        raise UserError(f"--record {record!r}: no signals given (expected INSTANCE.VARIABLE,...)")
    progress = _Progress(label)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            return run(
                args.ssp,
                variant=variant,
                scenario=args.scenario,
                overrides=args.set if overrides is None else overrides,
                stop_time=args.stop_time,
                step_size=args.step,
                algorithm=args.algorithm,
                emc=emc,
                coupling=getattr(args, "coupling", "jacobian"),
                signals=signals,
                interval=getattr(args, "interval", None),
                progress=progress,
            )
    finally:
        progress.close()


def _unit(key: str) -> str:
    from .metrics import METRIC_UNITS

    return METRIC_UNITS.get(key, "")


def _format_metrics(metrics: dict) -> list[str]:
    lines = []
    for key, value in metrics.items():
        if key != "corners":
            lines.append(f"  {key:14s} {value:.6g} {_unit(key)}")
    for corner, values in metrics.get("corners", {}).items():
        lines.append(f"  {corner}: " + "  ".join(f"{k} {v:.6g} {_unit(k)}" for k, v in values.items()))
    return lines


def _window_line(result) -> str:
    if result.window is None:
        return "  no metrics"
    scen = result.scenario_window
    of = f" (scenario's RMS window {scen[0]:g}-{scen[1]:g} s)" if scen else " (the whole recording)"
    return f"  metrics over {result.window[0]:g}-{result.window[1]:g} s{of}"


def _note_window(result, command: str, label: str = "") -> None:
    """A metric window that is not the scenario's, said on stderr."""
    if result.window_note:
        print(f"{PROG} {command}: note: {label}{result.window_note}", file=sys.stderr)


# -- commands ----------------------------------------------------------------------------------
def cmd_run(args) -> int:
    from .errors import RunInterrupted

    out = _out_dir(args.out) if args.out else None
    try:
        result = _run_one(args, variant=args.variant, emc=not args.no_emc, label="run")
    except RunInterrupted as exc:
        result = exc.result
    summary = result.summary()
    code = {"ok": 0, "interrupted": 130}.get(result.status, 1)
    if out:
        try:
            _write_outputs(out, result, summary)
        except KeyboardInterrupt:  # the metrics must not say "ok" for results not all written
            summary.update(status="interrupted", error="interrupted while writing the results")
            with contextlib.suppress(UserError):
                _write_json(out / "metrics.json", summary)
            print(f"{PROG} run: interrupted while writing to {out}; metrics.json says so", file=sys.stderr)
            return 130
    if args.json:
        _emit(summary)
    else:
        print(
            f"{result.variant} / {result.scenario or '(no scenario)'} / EMC {'on' if result.emc else 'off'}: "
            f"{result.status}, {result.steps} steps of {result.step_size:g} s in {result.wall_s:.2f} s"
        )
        print(_window_line(result))
        print("\n".join(_format_metrics(result.metrics)))
    _note_window(result, "run")
    if code == 130:
        t = getattr(result.exception, "time", None)
        at = f" at t={t:.6g} s" if t is not None else ""
        print(f"{PROG} run: interrupted{at}; what was recorded is kept", file=sys.stderr)
    elif code:
        print(f"{PROG} run: simulation failed: {result.error}", file=sys.stderr)
    return code


def _write_outputs(out: Path, result, summary: dict) -> None:
    """The recording, the plot, then ``metrics.json`` last and atomically: a ``metrics.json``
    is only there once everything it describes is written."""
    from .observer import write_csv, write_parquet

    try:
        (out / "metrics.json").unlink(missing_ok=True)  # a previous run's must not stand for this one
        write_parquet(result.recording, out / "recording.parquet")
        write_csv(result.recording, out / "recording.csv")
        if len(result.recording.index):
            from .plots import plot_traces

            plot_traces(
                result.recording, out / "traces.png", title=f"{result.variant} {result.scenario or ''}"
            )
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None
    _write_json(out / "metrics.json", summary)


def cmd_compare(args) -> int:
    from .metrics import percent_change
    from .ssp import open_ssp, variants

    archive, _ = open_ssp(args.ssp)
    with archive:
        available = variants(archive)
    wanted = [v.strip() for v in args.variants.split(",") if v.strip()] if args.variants else available
    unknown = [v for v in wanted if v not in available]
    if unknown:
        raise UserError(f"{args.ssp}: no variant(s) {unknown}; variants: {', '.join(available)}")
    emcs = {"both": (True, False), "on": (True,), "off": (False,)}[args.emc]
    overrides = _overrides_per_variant(args.ssp, wanted, args.set)
    runs = []
    for v in wanted:
        for emc in emcs:
            label = f"{v} EMC {'on' if emc else 'off'}"
            r = _run_one(args, variant=v, emc=emc, label=label, overrides=overrides[v])
            _note_window(r, "compare", f"{label}: ")
            runs.append(r)
    base = next((r for r in runs if r.variant == "Passive" and r.emc and r.status == "ok"), None)
    base = base or next((r for r in runs if r.status == "ok"), None)
    rows = []
    for r in runs:
        row = {
            "variant": r.variant,
            "emc": r.emc,
            "status": r.status,
            "metrics": r.metrics,
            "wall_s": round(r.wall_s, 6),
            "steps": r.steps,
        }
        if base is not None and r.status == "ok":
            row["change_pct"] = percent_change(r.metrics, base.metrics)
        if r.error:
            row["error"] = r.error
        rows.append(row)
    failed = [r for r in runs if r.status != "ok"]
    report = {
        "scenario": args.scenario,
        "baseline": {"variant": base.variant, "emc": base.emc} if base else None,
        "runs": rows,
        "units": {k: _unit(k) for k in _keys_of(runs)},
        "status": "ok" if not failed else "failed",
    }
    if args.json:
        _emit(report)
    else:
        keys = _keys_of(runs)
        ref = report["baseline"]
        where = f"{ref['variant']}, EMC {'on' if ref['emc'] else 'off'}" if ref else "nothing"
        print(f"scenario {args.scenario}; change against {where}")
        print(f"{'variant':16s} {'EMC':4s} " + " ".join(f"{k:>14s}" for k in keys))
        print(f"{'':21s} " + " ".join(f"{'[' + _unit(k) + ']':>14s}" for k in keys))
        for row in rows:
            vals = " ".join(f"{row['metrics'].get(k, math.nan):14.6g}" for k in keys)
            print(f"{row['variant']:16s} {'on' if row['emc'] else 'off':4s} {vals}  {row['status']}")
            if "change_pct" in row:
                pct = " ".join(
                    f"{row['change_pct'][k]:+13.2f}%"
                    if row["change_pct"].get(k) is not None
                    else f"{'-':>14s}"
                    for k in keys
                )
                print(f"{'':21s} {pct}")
    for r in failed:
        print(
            f"{PROG} compare: {r.variant} EMC {'on' if r.emc else 'off'} failed: {r.error}", file=sys.stderr
        )
    return 1 if failed else 0


def _keys_of(runs) -> list[str]:
    """The metric keys of the first run that has metrics."""
    for r in runs:
        if r.metrics:
            return [k for k in r.metrics if k != "corners"]
    return []


def _overrides_per_variant(ssp, variants: list[str], assignments: list[str]) -> dict[str, list[str]]:
    """``--set`` for each variant: an assignment to a component a variant lacks (the controller of
    ``Passive``) is left out of that variant's runs, and said so; one that names a component no
    compared variant has is bad input."""
    from .manipulator import parse_assignment
    from .ssp import open_ssp, read_system

    archive, _ = open_ssp(ssp)
    with archive:
        components = {v: {c.name for c in read_system(archive, v).components} for v in variants}
    out = {v: [] for v in variants}
    for text in assignments:
        comp = parse_assignment(text)[0]
        having = [v for v in variants if comp in components[v]]
        if not having:
            raise UserError(f"--set {text!r}: no compared variant has a component {comp!r}")
        for v in having:
            out[v].append(text)
        for v in sorted(set(variants) - set(having)):
            print(f"{PROG} compare: note: --set {text} not applied to {v} (no {comp!r})", file=sys.stderr)
    return out


def cmd_convergence(args) -> int:
    from .convergence import REFERENCE_STEP, convergence

    if args.out:
        _out_dir(args.out)

    steps = None
    if args.steps:
        try:
            steps = [_positive_float(x.strip()) for x in args.steps.split(",") if x.strip()]
        except argparse.ArgumentTypeError as exc:
            raise UserError(f"--steps: {exc}") from None
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    bars: list[_Progress] = []

    def progress(label: str) -> _Progress:
        for done in bars:
            done.close()
        bars.append(_Progress(f"  {label}"))
        return bars[-1]

    with contextlib.redirect_stdout(sys.stderr):
        study = convergence(
            args.ssp,
            variant=args.variant,
            scenario=args.scenario,
            overrides=args.set,
            stop_time=args.stop_time,
            steps=steps,
            reference_step=args.reference_step or REFERENCE_STEP,
            log=log,
            progress=progress,
        )
    for done in bars:
        done.close()
    report = study | {"status": "ok"}
    if args.out:
        _write_convergence(Path(args.out), report)
    if args.json:
        _emit(report)
    else:
        print(_convergence_table(report))
    return 0


def _convergence_table(study: dict) -> str:
    keys = [k for k in study["reference"] if k != "corners"]
    lines = [
        f"{study['variant']} / {study['scenario']} / {study['stop_time']:g} s; "
        f"default step {1e3 * study['default_step']:g} ms; reference step {study['reference_step']:g} s",
        f"{'coupling':9s} {'H [ms]':>7s} " + " ".join(f"{k:>11s}" for k in keys) + "  (relative error, %)",
    ]
    for r in study["runs"]:
        errs = " ".join(
            f"{100 * r['rel_err'][k]:+11.3f}" if r["rel_err"].get(k) is not None else f"{'-':>11s}"
            for k in keys
        )
        lines.append(f"{r['coupling']:9s} {1e3 * r['step']:7.3g} {errs}")
    lines.append(f"{'reference':17s} " + " ".join(f"{study['reference'][k]:11.4g}" for k in keys))
    return "\n".join(lines)


def _write_convergence(out: Path, study: dict) -> None:
    from .plots import plot_convergence

    try:
        out.mkdir(parents=True, exist_ok=True)
        _write_json(out / "convergence.json", study)
        keys = [k for k in study["reference"] if k != "corners"]
        rows = ["coupling,step_s," + ",".join(f"{k},{k}_rel_err" for k in keys)]
        rows.append("reference,," + ",".join(f"{study['reference'][k]!r}," for k in keys))
        for r in study["runs"]:
            cells = [f"{r['metrics'][k]!r},{r['rel_err'][k]!r}" for k in keys]
            rows.append(f"{r['coupling']},{r['step']!r}," + ",".join(cells))
        (out / "convergence.csv").write_text("\n".join(rows) + "\n")
        plot_convergence(study, out / "convergence.png")
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None


def cmd_paper(args) -> int:
    from .study import paper_study

    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be at least 1")
    _out_dir(args.out)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    with contextlib.redirect_stdout(sys.stderr):
        report = paper_study(args.ssp, args.out, quick=args.quick, workers=args.workers, log=log)
    markdown = report.pop("markdown")
    if args.json:
        _emit(report)
    else:
        print(markdown)
        print()
        print("\n".join(f"- {f}" for f in report["findings"]))
        print(f"\nwrote {args.out}/ (tables.md, findings.md, figures, runs/)")
    failed = [k for k, r in report["runs"].items() if r["status"] != "ok"]
    for k in failed:
        print(f"{PROG} paper: {k} failed: {report['runs'][k]['error']}", file=sys.stderr)
    return 1 if failed else 0


def cmd_sweep(args) -> int:
    import pandas as pd

    from .sweep import read_spec, sweep

    spec = read_spec(args.spec)
    out = _out_dir(args.out) if args.out else None

    def progress(done, total, point):
        print(f"sweep: {done}/{total} {point['values']} emc={point['emc']}", file=sys.stderr, flush=True)

    rows, interrupted = None, False
    try:
        with contextlib.redirect_stdout(sys.stderr):
            rows = sweep(
                spec,
                scheduler=args.scheduler,
                workers=args.workers,
                progress=progress,
                out_csv=out / "sweep.csv" if out else None,
            )
    except KeyboardInterrupt:
        interrupted = True
    if interrupted:
        where = f"; the finished points are in {out / 'sweep.csv'}" if out else ""
        if out:
            rows = pd.read_csv(out / "sweep.csv").to_dict("records")
            _write_json(out / "sweep.json", {"spec": spec.path, "points": rows, "status": "interrupted"})
        print(f"{PROG} sweep: interrupted{where}", file=sys.stderr)
        if args.json:
            _emit({"spec": spec.path, "points": rows or [], "status": "interrupted"})
        return 130
    failed = [r for r in rows if r["status"] != "ok"]
    report = {
        "spec": spec.path,
        "points": rows,
        "units": {k: _unit(k) for k in rows[0] if _unit(k)} if rows else {},
        "status": "ok" if not failed else "failed",
    }
    if out:
        _write_json(out / "sweep.json", report)
    if args.json:
        _emit(report)
    else:
        print(pd.DataFrame(rows).to_string(index=False))
    for r in failed:
        print(f"{PROG} sweep: point failed: {r.get('error')}", file=sys.stderr)
    return 1 if failed else 0


def _out_dir(text: str | Path) -> Path:
    """``--out DIR``, created and checked writable before anything runs (an unusable folder is
    bad input, not a finished run's results thrown away)."""
    out = Path(text)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".iwm_write_check_"):
            pass
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results there: {exc.strerror or exc}") from None
    return out


def _write_json(path: Path, obj: dict) -> None:
    """Write ``obj`` as JSON to ``path`` atomically; an error is bad input naming the folder."""
    from .jsonio import write_json

    try:
        write_json(path, obj)
    except OSError as exc:
        raise UserError(f"--out {path.parent}: cannot write results: {exc}") from None


def cmd_validate(args) -> int:
    from .validate import validate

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


def cmd_scenarios(args) -> int:
    from .scenarios import list_scenarios, scenario_binding, vehicle_scenario
    from .ssp import open_ssp

    archive, _ = open_ssp(args.ssp)
    rows = []
    with archive:
        for name in list_scenarios(archive):
            binding = scenario_binding(archive, name)
            params = {p.name: p.value for p in binding.parameters}
            row = {"name": name, "file": binding.origin}
            try:
                s = vehicle_scenario(params)
            except UserError:
                s = None
            if s is not None:
                row.update(
                    kind=s.kind,
                    v_start=s.v_start,
                    v_end=s.v_end,
                    duration=s.duration,
                    window=list(s.analysis_window()),
                )
            rows.append(row)
    if args.json:
        _emit({"scenarios": rows, "status": "ok"})
    else:
        for r in rows:
            if "kind" in r:
                print(
                    f"{r['name']:14s} {r['kind']:9s} {r['v_start']:5.1f} -> {r['v_end']:5.1f} m/s  "
                    f"{r['duration']:5.1f} s  RMS window {r['window'][0]:g}-{r['window'][1]:g} s"
                )
            else:
                print(r["name"])
    return 0


def cmd_uef(args) -> int:
    from . import characteristic

    out = _out_dir(args.out)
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
    try:
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return int(exc.code or 0) if isinstance(exc.code, int) else 0
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_Formatter())
        logging.basicConfig(
            level=logging.DEBUG if args.verbose else logging.WARNING, handlers=[handler], force=True
        )
        if getattr(args, "ssp", "") is None:
            from .runs import default_ssp

            args.ssp = str(default_ssp())
        return args.func(args)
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
        print(f"{PROG}: internal error: {type(exc).__name__}: {exc}".splitlines()[0], file=sys.stderr)
        if wants_json:
            _emit({"status": "failed", "error": f"internal error: {type(exc).__name__}: {exc}"})
        return 1


def _terminate(signum, frame):  # SIGTERM ends a run like Ctrl-C: instances freed, partial results kept
    raise KeyboardInterrupt


def entry() -> None:
    """The console script: :func:`main`, then exit without Python's finalisation.

    Why: a process that ran pythonfmu 0.7.0 FMUs sometimes aborts in the C libraries' exit
    handlers ("corrupted double-linked list" under ``_dl_fini``; 1–4 processes in 100 here),
    after every instance was freed. Valgrind shows the cause: pythonfmu's exit-time destructor
    ``finalizePythonInterpreter`` in each FMU binary uses an object that the exit handlers freed
    before it (a use after free in pythonfmu). Leaving through ``os._exit`` skips those
    handlers. Everything is written and flushed before; :func:`main` itself returns normally, for
    callers in Python."""
    signal.signal(signal.SIGTERM, _terminate)
    faulthandler.enable()  # a crash in native code says so on stderr, with the Python stack
    code = main()
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    entry()
