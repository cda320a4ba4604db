"""Every master algorithm against the monolithic reference (docs/model.md, "The coupling in any
master"): ``const_20`` and ``accel_0_5``, Passive, PID and DMPC, EMC on and off, at the default
macro step, with the vehicle's ``uef_linearisation`` = 1 (the SSP's: the UEF re-expanded from
where it was evaluated) and = 0 (the coupling before it: the UEF taken as evaluated at the
vehicle's eccentricity at the step's start).

``python -m benchmarks.study_algorithms [SSP] [--out DIR] [--from DIR] [--workers N]``

Writes ``algorithms.json`` (every run's metrics and relative errors) and ``tables.md`` to
``--out``; ``--from DIR`` re-reads a ``algorithms.json`` instead of running. Takes ≈15 min on 2
cores.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .studies import CASES, KEYS, NAME, parse_study_args, study_parser

__all__ = ["CASES", "main", "run_case", "tables"]


def run_case(job: tuple[str | None, str, str]) -> dict:
    """One variant × scenario: the reference with and without EMC, then each algorithm with
    each mode (EMC on) and with the SSP's mode (EMC off)."""
    from orchestrator.core.algorithm import ALGORITHMS
    from orchestrator.study.convergence import reference_run, relative_errors, worst_corner
    from orchestrator.study.scenario_run import run

    ssp, variant, scenario = job
    case = dict(variant=variant, scenario=scenario)
    ref = {emc: reference_run(ssp, emc=emc, **case) for emc in (True, False)}
    out = {"variant": variant, "scenario": scenario, "reference": {}, "runs": []}
    for emc in (True, False):
        out["reference"]["on" if emc else "off"] = ref[emc]["metrics"]
    for algorithm in ALGORITHMS:
        for mode, emc in ((1, True), (0, True), (1, False)):
            res = run(
                ssp,
                algorithm=algorithm,
                emc=emc,
                overrides=[f"vehicle.uef_linearisation={mode}"],
                **case,
            ).raise_for_status()
            err = relative_errors(res.metrics, ref[emc]["metrics"])
            out["runs"].append(
                {
                    "algorithm": algorithm,
                    "mode": mode,
                    "emc": emc,
                    "metrics": res.metrics,
                    "rel_err": err,
                    "worst_pooled": max(abs(err[k]) for k in KEYS),
                    "worst_corner": worst_corner(err),
                    "wall_s": res.wall_s,
                }
            )
    return out


def _find(case: dict, algorithm: str, mode: int, emc: bool) -> dict:
    return next(r for r in case["runs"] if (r["algorithm"], r["mode"], r["emc"]) == (algorithm, mode, emc))


def tables(cases: list[dict]) -> str:
    """docs/model.md's table: per case and algorithm, the SSP's coupling against the reference
    (worst |relative error| over the six metrics pooled and per corner, RE and body acceleration,
    the EMC effect RE_on/RE_off relative to the reference's), and RE with the earlier coupling."""
    from orchestrator.core.algorithm import ALGORITHMS

    lines = [
        "| scenario | variant | algorithm | worst pooled | worst corner | RE | body acc. | EMC effect "
        "| RE, `uef_linearisation = 0` |",
        "|---" * 9 + "|",
    ]
    for c in cases:
        ref = c["reference"]["on"]["re_rms"] / c["reference"]["off"]["re_rms"]
        for algorithm in ALGORITHMS:
            r, off, old = (_find(c, algorithm, m, e) for m, e in ((1, True), (1, False), (0, True)))
            effect = r["metrics"]["re_rms"] / off["metrics"]["re_rms"] / ref - 1
            lines.append(
                f"| {c['scenario']} | {NAME[c['variant']]} | {algorithm} | {100 * r['worst_pooled']:.2f} | "
                f"{100 * r['worst_corner']:.2f} | {100 * r['rel_err']['re_rms']:+.2f} | "
                f"{100 * r['rel_err']['bva_rms']:+.2f} | {100 * effect:+.2f} | "
                f"{100 * old['rel_err']['re_rms']:+.2f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = study_parser("study_algorithms", __doc__.split("\n\n")[0], ssp=None, out="results/algorithms")
    p.add_argument("--from", dest="source", metavar="DIR")
    args, out = parse_study_args(p, argv)
    if args.source:
        cases = json.loads((Path(args.source) / "algorithms.json").read_text())
    else:
        jobs = [(args.ssp, v, s) for v, s in CASES]
        with ProcessPoolExecutor(args.workers) as pool:
            cases = list(pool.map(run_case, jobs))
        from orchestrator.core.jsonio import write_json

        write_json(out / "algorithms.json", cases)
    text = tables(cases)
    (out / "tables.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
