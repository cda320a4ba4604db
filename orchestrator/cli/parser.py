"""The command line's parser: every command, its options and what it does (``set_defaults``)."""

from __future__ import annotations

import argparse

from orchestrator.cli import commands as c
from orchestrator.cli.terminal import PROG
from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.errors import UserError

__all__ = ["build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so ``main`` returns the exit code."""

    def error(self, message):
        raise UserError(f"{self.prog}: {message}")

    # a command whose two optional positionals may stand either side of its options (argparse
    # alone takes `SSP --variant X COMPONENT`'s COMPONENT for an unrecognized argument)
    intermixed = False

    def parse_known_args(self, args=None, namespace=None):
        if not self.intermixed:
            return super().parse_known_args(args, namespace)
        self.intermixed = False  # parse_known_intermixed_args calls parse_known_args itself
        try:
            return self.parse_known_intermixed_args(args, namespace)
        finally:
            self.intermixed = True


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="FMI co-simulation of the electromechanical coupling in in-wheel-motor EVs.",
        epilog="Exit codes: 0 ok, 1 failed simulation, 2 bad input, 130 interrupted.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log FMU messages (stderr)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    jsons: list[tuple[argparse.ArgumentParser, str]] = []

    def command(name, *, func, help, description, json_help="print one JSON object on stdout", **does):
        """A command's parser: what it runs and does (``set_defaults``), ``--json`` last."""
        cmd = sub.add_parser(name, help=help, description=description)
        cmd.set_defaults(func=func, **does)
        jsons.append((cmd, json_help))
        return cmd

    def ssp_arg(p):
        p.add_argument(
            "ssp",
            nargs="?",
            default=None,
            metavar="SSP",
            help="SSP archive, folder or .ssd (default: $IWM_COSIM_SSP, else build/ssp/IwmEv.ssp in "
            "the working folder, else the one built in the project folder)",
        )

    def seconds(p, flag: str, metavar: str, text: str) -> None:
        """An option taking a positive number of seconds."""
        p.add_argument(flag, type=c.positive_float, metavar=metavar, help=text)

    def sim_args(p):
        seconds(p, "--stop-time", "T", "stop time in s (default: the scenario's duration)")
        seconds(p, "--step", "H", "macro step in s (default: the SSP's)")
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
            "--variant",
            default=None,
            metavar="NAME",
            help="SSD variant NAME.ssd or the name its SSD gives itself (default SystemStructure, "
            "whose own name is Dmpc)",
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

    p = command(
        "run",
        func=c.cmd_run,
        steps_fmus=True,
        plots=True,
        help="run one scenario of one variant",
        description="Run one scenario of one SSP variant.",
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
    seconds(p, "--interval", "S", "recording interval in s (default: the macro step)")
    p.add_argument(
        "--out", metavar="DIR", help="write recording (Parquet, CSV), metrics JSON and PNG traces here"
    )
    p.add_argument(
        "--realtime",
        nargs="?",
        const=1.0,
        type=c.positive_float,
        metavar="FACTOR",
        help="pace the run against the wall clock: FACTOR simulated seconds per wall-clock second "
        "(default 1 = the wall clock, 2 = twice as fast); a step that falls behind is counted, the "
        "run goes on",
    )
    p.add_argument(
        "--realtime-strict",
        action="store_true",
        help="with --realtime: a step that ends after its wall-clock deadline fails the run (exit 1)",
    )
    p.add_argument(
        "--stream",
        metavar="udp://HOST:PORT",
        help="send every recorded sample as one JSON datagram to HOST:PORT (a name, an IPv4 address "
        "or [IPv6]) while the run goes; nobody listening changes nothing",
    )

    p = command(
        "compare",
        func=c.cmd_compare,
        steps_fmus=True,
        help="run a scenario over variants and EMC on/off",
        description="Compare variants (and EMC on/off) on one scenario.",
    )
    ssp_arg(p)
    p.add_argument("--scenario", required=True, metavar="NAME")
    p.add_argument(
        "--variants",
        metavar="A,B,...",
        help="variants to compare (default: all in the SSP; Dmpc names SystemStructure)",
    )
    p.add_argument(
        "--emc", choices=("both", "on", "off"), default="on", help="EMC on, off or both (default on)"
    )
    sim_args(p)
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write compare.json, compare_traces.png (the runs' traces) and compare_metrics.png "
        "(a bar chart of the metrics' change) here",
    )

    p = command(
        "export",
        func=c.cmd_export,
        help="write one variant and scenario as a single-system SSP for other tools",
        description="Write a ready-to-run single-system SSP (SystemStructure.ssd, the FMUs it "
        "needs, the variant's bindings, the scenario and the overrides applied) that libcosim, "
        "Ecos and fmpy run (README, 'Using the SSP in other tools').",
    )
    ssp_arg(p)
    case_args(p)
    p.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")

    p = command(
        "validate",
        func=c.cmd_validate,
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

    p = command(
        "scenarios",
        func=c.cmd_scenarios,
        help="list the scenario parameter sets",
        description="List the scenarios of an SSP.",
    )
    ssp_arg(p)

    p = command(
        "params",
        func=c.cmd_params,
        help="list the parameters: value, unit, default, range, source",
        description="List every parameter of every component of an SSP variant (or of COMPONENT): "
        "the value a run would use and its unit, the FMU's default where it differs, the declared "
        "range, where the value comes from (the parameter file the SSD binds, the scenario, --set, "
        "or the FMU's default) and the description. Given one argument, a path (an existing file or "
        "folder, or a name ending in .ssp or .ssd or holding a /) is the SSP and anything else the "
        "COMPONENT; give both to name a component like a file.",
    )
    ssp_arg(p)
    p.add_argument(
        "component", nargs="?", default=None, metavar="COMPONENT", help="one component (default: all)"
    )
    case_args(p)
    p.intermixed = True

    p = command(
        "container",
        func=c.cmd_container,
        help="the whole coupled system as one FMU (fmu-manipulation-toolbox)",
        description="Build one FMI 2.0 co-simulation FMU holding every component of an SSP variant, "
        "wired as the SSD, with the variant's parameter bindings, a scenario and --set overrides as "
        "start values, and the vehicle's, the UEFs' and the controller's forces as outputs.",
    )
    ssp_arg(p)
    case_args(p, "const_20")
    seconds(p, "--step", "H", "internal step in s (default: the SSP's)")
    seconds(p, "--stop-time", "T", "default stop time (default: the scenario's)")
    p.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU to write")

    p = command(
        "convergence",
        func=c.cmd_convergence,
        steps_fmus=True,
        plots=True,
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
    seconds(p, "--reference-step", "S", "reference step in s (default 1e-4)")
    seconds(p, "--stop-time", "T", "stop time (default: scenario)")
    p.add_argument("--out", metavar="DIR", help="write convergence.json, convergence.csv and a PNG here")

    p = command(
        "paper",
        func=c.cmd_paper,
        plots=True,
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

    p = command(
        "sweep",
        func=c.cmd_sweep,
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

    p = command(
        "uef",
        func=c.cmd_uef,
        plots=True,
        json_help="print the table as one JSON object on stdout",
        help="tabulate and plot the motor's UEF against eccentricity",
        description="Tabulate and plot the motor's UEF against eccentricity.",
    )
    p.add_argument("--out", metavar="DIR", default="results/uef", help="output folder (default results/uef)")
    for cmd, text in jsons:
        cmd.add_argument("--json", action="store_true", help=text)
    return parser
