"""Pieces shared by the co-simulation study scripts (``python -m benchmarks.study_*``): the cases of
the accuracy studies and the command line they start with."""

from __future__ import annotations

import argparse
from pathlib import Path

from orchestrator.study.metrics import METRIC_KEYS as KEYS

__all__ = ["CASES", "KEYS", "NAME", "SCENARIOS", "VARIANTS", "parse_study_args", "study_parser"]

VARIANTS = ("Passive", "Pid", "SystemStructure")
SCENARIOS = ("const_20", "accel_0_5")
#: (variant, scenario) of the accuracy studies, scenario by scenario
CASES = tuple((v, s) for s in SCENARIOS for v in VARIANTS)
#: the variants' names in the tables
NAME = {"Passive": "Passive", "Pid": "PID", "SystemStructure": "DMPC"}


def study_parser(module: str, description: str, *, ssp: str | None, out: str) -> argparse.ArgumentParser:
    """``python -m benchmarks.<module> [SSP] [--out DIR]`` (defaults ``ssp``, ``out``); add the
    study's own options, then :func:`parse_study_args`."""
    parser = argparse.ArgumentParser(prog=f"python -m benchmarks.{module}", description=description)
    parser.add_argument("ssp", nargs="?", default=ssp)
    parser.add_argument("--out", default=out)
    return parser


def parse_study_args(parser: argparse.ArgumentParser, argv: list[str] | None):
    """``parser`` with ``--workers N`` (processes, default 2) last, parsed from ``argv``: returns
    the arguments and the ``--out`` folder, made if missing."""
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return args, out
