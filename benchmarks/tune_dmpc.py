"""Controller tuning on the coupled co-simulation: the PID calibrated to the paper's PID column,
the DMPC searched globally for the paper's reductions, robustness on more road seeds, and the
centralised MPC's trade-off where targets conflict.

``python -m benchmarks.tune_dmpc [SSP] [--out DIR] [--samples N] [--rounds N] [--workers N]
[--scheduler ADDRESS]``

Every evaluation is a real co-simulation (``orchestrator.study.scenario_run.run`` through
``orchestrator.core.sweep.sweep`` on Dask: a local cluster of ``--workers`` processes, or the cluster
at ``--scheduler``), on ``const_20`` (Table 2) and ``accel_0_5`` (Table 1), EMC on. Stages, each
one sweep whose spec and ``sweep.csv`` are kept in ``--out``:

1. ``passive``: the Passive variant, road seeds 1, 2, 3.
2. ``pid``: the PID's eight non-zero gains (``kd_pitch`` stays 0) — a scrambled Sobol design in
   log space (× 1/4 … 4 of the defaults), then a coordinate pattern search (× and ÷ a factor,
   halved when no move improves) — minimising the squared distance of its Table 2 reductions
   to the paper's PID column (how the PID was calibrated before, on the new road).
3. ``dmpc``: the DMPC's output and input scales (``ref_*``; a smaller scale is a larger weight),
   the same design and search, minimising the *shortfall*: the sum over both tables of the
   points by which a reduction misses the paper's DMPC value (TDL: worse than +10 %), plus the
   points by which it is worse than the calibrated PID.
4. ``seeds``: the tuned PID and DMPC on road seeds 2 and 3.
5. ``centralised``: the DMPC's Sobol design again with ``controller.centralised = true`` — the
   best a controller of this structure can do — for the trade-off figure.

Writes ``tuning.json`` (every run's reductions, the chosen parameters, the tables of all three
seeds) and ``tuning.md``, and ``pareto.png`` (the centralised MPC's reductions on the two metrics
the tuned DMPC misses most, non-dominated points marked, against the paper's targets).
Deterministic: the Sobol design is seeded; the same SSP gives the same numbers.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from fmus.models.pid import PidParams

from .search import coordinate_search, pareto_mask, scale_move
from .study_controllers import KEYS, PAPER, TARGETS, reductions
from .study_cosim_controllers import default_value as dmpc_default

__all__ = ["main", "shortfall", "pid_distance", "pareto_mask", "pattern_search"]

SCENARIOS = ("const_20", "accel_0_5")
SEEDS = (1, 2, 3)
DMPC_SEARCH = ("ref_acc", "ref_pitch", "ref_roll", "ref_sd", "ref_re", "ref_td", "ref_force")
PID_SEARCH = tuple(
    f"{g}_{mode}"
    for mode in ("heave", "pitch", "roll")
    for g in ("kp", "ki", "kd")
    if (g, mode) != ("kd", "pitch")
)
SPAN = 4.0  # the global design covers default / SPAN … default * SPAN
#: the paper's PID reductions, Table 2 (%)
PID_TARGET = reductions(
    {k: v[1] for k, v in PAPER["const_20"].items()}, {k: v[0] for k, v in PAPER["const_20"].items()}
)


def pid_default(name: str) -> float:
    gain, mode = name.split("_")
    return float(getattr(PidParams(), mode)[("kp", "ki", "kd").index(gain)])


def shortfall(red: dict[str, dict[str, float]], pid: dict[str, dict[str, float]] | None) -> float:
    """Points (%) by which the reductions ``red[scenario][metric]`` miss the paper's DMPC targets
    (TDL: −10 % allowed), plus the points by which they fall below the PID's ``pid``."""
    total = 0.0
    for scen, targets in TARGETS.items():
        for k, target in targets.items():
            total += max(0.0, target - red[scen][k])
            if pid is not None:
                total += max(0.0, pid[scen][k] - red[scen][k])
    return total


def pid_distance(red_20: dict[str, float]) -> float:
    """Squared distance (points²) of the Table 2 reductions to the paper's PID column."""
    return sum((red_20[k] - PID_TARGET[k]) ** 2 for k in KEYS)


class Tuner:
    """Runs the stages; every co-simulation goes through one sweep per batch of points."""

    def __init__(self, ssp: str | None, out: Path, workers: int, scheduler: str | None):
        self.ssp, self.out, self.workers, self.scheduler = ssp, out, workers, scheduler
        self.runs = 0
        self.batches: list[dict] = []

    def sweep(
        self,
        name: str,
        variant: str,
        design: list[dict],
        *,
        seed: int | None = 1,
        fixed=(),
        scenarios=SCENARIOS,
        failures: str = "raise",
    ) -> list[dict]:
        """Every point of ``design`` in each of ``scenarios`` on road ``seed`` (None: the design
        sets it) → per point ``{scenario: metrics}``; a failed run raises, or with
        ``failures="skip"`` leaves its scenario out of the point's dict (its error is printed)."""
        from orchestrator.core.sweep import read_spec, sweep
        from orchestrator.study.scenario_run import ScenarioRun

        folder = self.out / name
        folder.mkdir(parents=True, exist_ok=True)
        spec = {
            "variant": variant,
            "scenario": list(scenarios),
            "set": ([] if seed is None else [f"vehicle.road_seed={seed}"]) + list(fixed),
            "points": design,
        }
        if self.ssp:
            spec["ssp"] = str(Path(self.ssp).resolve())
        path = folder / "spec.json"
        path.write_text(json.dumps(spec, indent=1))
        t0 = time.perf_counter()
        n = len(design) * len(scenarios)
        rows = sweep(
            read_spec(path, ScenarioRun),
            scheduler=self.scheduler,
            workers=self.workers,
            out_csv=folder / "sweep.csv",
            progress=lambda done, total, _pt: print(
                f"  {name}: {done}/{total} runs", end="\r", file=sys.stderr
            ),
        )
        print(file=sys.stderr)
        self.runs += n
        self.batches.append({"name": name, "runs": n, "wall_s": round(time.perf_counter() - t0, 1)})
        out = [{} for _ in design]
        for i, r in enumerate(rows):
            if r["status"] != "ok" and failures == "skip":
                print(
                    f"  {name}: run {i} ({r.get('scenario')}) {r['status']}: {r.get('error')}",
                    file=sys.stderr,
                )
                continue
            if r["status"] != "ok":
                raise RuntimeError(f"{name}: run {i} ({r.get('scenario')}) {r['status']}: {r.get('error')}")
            out[i % len(design)][r["scenario"]] = {k: float(r[k]) for k in KEYS}
        return out


def sobol(names: tuple[str, ...], defaults: dict[str, float], n: int, seed: int) -> list[dict]:
    """``n`` scrambled-Sobol points in log space around ``defaults`` (× 1/SPAN … SPAN), the
    defaults themselves first."""
    from scipy.stats import qmc

    u = qmc.Sobol(len(names), scramble=True, seed=seed).random(n)
    pts = [dict(defaults)]
    for row in u:
        pts.append({k: defaults[k] * SPAN ** (2.0 * x - 1.0) for k, x in zip(names, row, strict=True)})
    return pts


def pattern_search(
    tuner: Tuner, name, variant, best: dict, best_score: float, score, rounds: int, **sweep_kw
):
    """Minimise ``score`` (a point's sweep result → number) from ``best`` (parameter → value) by
    :func:`benchmarks.search.coordinate_search`, each round one sweep ``<name>-round<r>``: every
    parameter × and ÷ ``factor`` (2 at first); the best improving move is taken; the factor is
    halved (in log) when none improves. Returns (best, score, log)."""
    names = list(best)

    def point(u) -> dict:
        return {k: float(x) for k, x in zip(names, u, strict=True)}

    def evaluate(moves, r):
        results = tuner.sweep(f"{name}-round{r + 1}", variant, [point(v) for v in moves], **sweep_kw)
        return [score(res) for res in results]

    u, best_score, log = coordinate_search(
        evaluate,
        [best[k] for k in names],
        best_score,
        rounds,
        2.0,
        move=scale_move,
        refine=math.sqrt,
        minimise=True,
    )
    log = [  # tuning.json's names
        {
            "round": e["round"],
            "factor": e["step"],
            "best_move_score": e["best_move"],
            "improved": e["improved"],
        }
        for e in log
    ]
    return point(u), best_score, log


def search_from_best(tuner: Tuner, name, variant, design: list[dict], runs: list, score, rounds: int, **kw):
    """:func:`pattern_search` from the point of a global ``design`` whose run (``runs``, in
    design order) scores lowest. Returns (best, score, log)."""
    scores = [score(r) for r in runs]
    i = int(np.argmin(scores))
    return pattern_search(tuner, name, variant, design[i], scores[i], score, rounds, **kw)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.tune_dmpc", description=__doc__.split("\n\n")[0])
    ap.add_argument("ssp", nargs="?", default=None)
    ap.add_argument("--out", default="results/tuning")
    ap.add_argument(
        "--samples", type=int, default=32, help="Sobol points besides the defaults (a power of 2)"
    )
    ap.add_argument("--rounds", type=int, default=3, help="pattern-search rounds")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tuner = Tuner(args.ssp, out, args.workers, args.scheduler)
    t0 = time.perf_counter()
    report: dict = {}

    passive_runs = tuner.sweep("passive", "Passive", [{"vehicle.road_seed": s} for s in SEEDS], seed=None)
    passive = dict(zip(SEEDS, passive_runs, strict=True))

    def red(res: dict, seed: int = 1) -> dict:
        return {scen: reductions(res[scen], passive[seed][scen]) for scen in res}

    # -- PID: calibrated to the paper's PID column (Table 2) ----------------------------------
    pid_defaults = {f"controller.{k}": pid_default(k) for k in PID_SEARCH}
    pid_design = sobol(tuple(pid_defaults), pid_defaults, args.samples, seed=11)
    table2 = ("const_20",)  # the PID is calibrated on Table 2 alone, as before
    pid_runs = tuner.sweep("pid-global", "Pid", pid_design, scenarios=table2)

    def pid_objective(res: dict) -> float:
        return pid_distance(red(res)["const_20"])

    pid_best, pid_score, pid_log = search_from_best(
        tuner, "pid", "Pid", pid_design, pid_runs, pid_objective, args.rounds, scenarios=table2
    )
    pid_res = tuner.sweep("pid-best", "Pid", [pid_best])[0]
    pid_red = red(pid_res)
    report["pid"] = {"parameters": pid_best, "distance": pid_score, "search": pid_log, "reductions": pid_red}

    # -- DMPC: global design, then local search ------------------------------------------------
    dmpc_defaults = {f"controller.{k}": dmpc_default(k) for k in DMPC_SEARCH}
    design = sobol(tuple(dmpc_defaults), dmpc_defaults, args.samples, seed=7)
    runs = tuner.sweep("dmpc-global", "SystemStructure", design)
    reds = [red(r) for r in runs]
    scores = [shortfall(r, pid_red) for r in reds]

    def dmpc_objective(res: dict) -> float:
        return shortfall(red(res), pid_red)

    best, best_score, dmpc_log = search_from_best(
        tuner, "dmpc", "SystemStructure", design, runs, dmpc_objective, args.rounds
    )
    report["dmpc"] = {
        "parameters": best,
        "shortfall": best_score,
        "default_shortfall": scores[0],
        "search": dmpc_log,
        "global": [
            {"parameters": d, "reductions": r, "shortfall": s}
            for d, r, s in zip(design, reds, scores, strict=True)
        ],
    }

    # -- every seed: passive, tuned PID, tuned DMPC -------------------------------------------
    tables = {}
    for s in SEEDS:
        p = tuner.sweep(f"seed{s}-pid", "Pid", [pid_best], seed=s)[0]
        d = tuner.sweep(f"seed{s}-dmpc", "SystemStructure", [best], seed=s)[0]
        tables[s] = {"passive": passive[s], "pid": p, "dmpc": d, "pid_red": red(p, s), "dmpc_red": red(d, s)}
        tables[s]["shortfall"] = shortfall(tables[s]["dmpc_red"], tables[s]["pid_red"])
    report["seeds"] = tables

    # -- the centralised MPC's reach ------------------------------------------------------------
    cen = tuner.sweep("centralised", "SystemStructure", design, fixed=("controller.centralised=true",))
    report["centralised"] = [
        {"parameters": d, "reductions": red(r)} for d, r in zip(design, cen, strict=True)
    ]

    report["runs"] = tuner.runs
    report["batches"] = tuner.batches
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    (out / "tuning.json").write_text(json.dumps(report, indent=1, default=float))
    from .tune_report import write_report

    write_report(report, out)
    print(f"wrote {out}/ (tuning.json, tuning.md, pareto.png): {tuner.runs} runs, {report['wall_s']} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
