"""The MPC's reach: can any weighting of the paper's controller structure meet all six targets of
a table at once, and on another road seed?

``python -m benchmarks.reach_mpc [SSP] [--controller distributed|centralised] [--out DIR]
[--samples N] [--rounds N] [--workers N] [--scheduler ADDRESS] [--tuned TUNING_JSON]``

``--controller centralised`` (``controller.centralised = true``) minimises the whole car's cost in
one QP; ``distributed`` is the DMPC itself (four corner QPs, at most ``coord_iterations`` Jacobi
exchanges). A lower cost is not a better metric: the truncated coordination is a different
controller, and on some metrics a better one, so the two are searched alike and reported side by
side. Searched, as real co-simulations (``orchestrator.core.sweep`` on Dask, EMC on), in a unit cube
mapped to:

- the seven scales ``ref_*`` (the weights: a smaller scale is a larger weight), log-uniform over
  1/8 … 8 of the defaults (the tuning's ``SPAN`` is 4);
- ``fast_filter`` in [0, 1] (how much of the stator-rotor modes' ringing the controller ignores:
  0 lets it act on them — the RE lever);
- ``horizon`` 6 … 16 steps and ``period`` 3 … 8 ms (whole milliseconds: the master's step).

Objective per table: the *worst margin* ``min_k (reduction_k − target_k)`` over the six metrics
(TDL: −10 % allowed); ≥ 0 means every target met. Stages:

1. ``reach-global``: a scrambled Sobol design (the defaults first) on const_20 and accel_0_5, seed 1.
2. ``reach-<scenario>-round<r>``: per table, a coordinate search in the cube from its best point
   (each coordinate ± a step, the best improving move taken, the step halved when none improves).
3. ``reach-seed2``: const_20 on road seed 2 (where the tuned DMPC's pitch falls short), the
   defaults, the first 32 Sobol points and the two searches' best points — the worst margin
   against the targets less 3 points (the issue's robustness band).

Writes ``reach.json`` and ``reach.md`` (the best worst margin per table and seed, with the metric
that binds) and ``reach.png`` (per table, each metric's reduction against the worst margin of the
other five, every point evaluated, the non-dominated ones joined: the paper's target needs a point
at or above-right of its star). Deterministic: the design is seeded.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .search import coordinate_search, pareto_mask
from .study_controllers import KEYS, LABELS, TARGETS, reductions
from .study_cosim_controllers import default_value
from .tune_dmpc import SCENARIOS, Tuner

__all__ = ["DIMENSIONS", "ROBUST_BAND", "decode", "main", "worst_margin", "binding", "coordinate_search"]

REFS = ("ref_acc", "ref_pitch", "ref_roll", "ref_sd", "ref_re", "ref_td", "ref_force")
REF_SPAN = 8.0
HORIZON = (6, 16)  # steps
PERIOD_MS = (3, 8)  # whole milliseconds: the master's step
#: name → how a unit coordinate maps to the FMU parameter
DIMENSIONS = (*REFS, "fast_filter", "horizon", "period")
ROBUST_BAND = 3.0  # points: the "within 3 points on seeds 2 and 3"
SEED_CHECK = (2,)  # seed 3 misses only what seed 1 misses (tuning.md)
SEED_DESIGN = 32  # Sobol points of the seed check besides the defaults


def decode(u) -> dict[str, float | int]:
    """Controller parameters (``controller.<name>``) of a point ``u`` of the unit cube."""
    u = np.asarray(u, dtype=float)
    if u.shape != (len(DIMENSIONS),) or not (np.all(u >= 0.0) and np.all(u <= 1.0)):
        raise ValueError(f"a point of the unit cube of {len(DIMENSIONS)} dimensions, got {u}")
    out: dict[str, float | int] = {}
    for name, x in zip(DIMENSIONS, u, strict=True):
        if name in REFS:
            out[f"controller.{name}"] = float(default_value(name) * REF_SPAN ** (2.0 * x - 1.0))
        elif name == "fast_filter":
            out["controller.fast_filter"] = float(x)
        elif name == "horizon":
            out["controller.horizon"] = int(round(HORIZON[0] + (HORIZON[1] - HORIZON[0]) * x))
        else:  # period, whole milliseconds
            out["controller.period"] = int(round(PERIOD_MS[0] + (PERIOD_MS[1] - PERIOD_MS[0]) * x)) / 1000.0
    return out


def encode_defaults() -> np.ndarray:
    """The unit point closest to the DMPC's defaults (refs at the centre)."""
    u = np.full(len(DIMENSIONS), 0.5)
    u[DIMENSIONS.index("fast_filter")] = default_value("fast_filter")
    u[DIMENSIONS.index("horizon")] = (default_value("horizon") - HORIZON[0]) / (HORIZON[1] - HORIZON[0])
    u[DIMENSIONS.index("period")] = (1000 * default_value("period") - PERIOD_MS[0]) / (
        PERIOD_MS[1] - PERIOD_MS[0]
    )
    return u


def worst_margin(red: dict[str, float], scenario: str, band: float = 0.0, skip: str | None = None) -> float:
    """``min_k (red_k − target_k + band)`` over the scenario's metrics (without ``skip``)."""
    return min(red[k] - TARGETS[scenario][k] + band for k in KEYS if k != skip)


def binding(red: dict[str, float], scenario: str) -> str:
    """The metric with the smallest margin."""
    return min(KEYS, key=lambda k: red[k] - TARGETS[scenario][k])


def _point(u, runs: dict, passive: dict) -> dict:
    """A design point: its cube coordinates, parameters and reductions per scenario run."""
    u = [float(x) for x in u]
    return {
        "u": u,
        "parameters": decode(u),
        "reductions": {s: reductions(m, passive[s]) for s, m in runs.items()},
    }


def _score(point: dict, scenario: str, band: float = 0.0) -> float:
    """The point's worst margin on ``scenario`` (−inf if that run failed)."""
    red = point["reductions"].get(scenario)
    return -math.inf if red is None else worst_margin(red, scenario, band)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.reach_mpc", description=__doc__.split("\n\n")[0])
    ap.add_argument("ssp", nargs="?", default=None)
    ap.add_argument("--controller", choices=("distributed", "centralised"), default="centralised")
    ap.add_argument("--out", default="results/reach")
    ap.add_argument(
        "--samples", type=int, default=64, help="Sobol points besides the defaults (a power of 2)"
    )
    ap.add_argument("--rounds", type=int, default=2, help="coordinate-search rounds per table")
    ap.add_argument("--step", type=float, default=0.125, help="first coordinate step (unit cube)")
    ap.add_argument("--scenarios", nargs="+", choices=SCENARIOS, default=list(SCENARIOS))
    ap.add_argument("--compare", nargs="*", default=[], help="reach.json files drawn in the same figure")
    ap.add_argument("--resume", default=None, help="reach.json of an earlier run: go on with its searches")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument(
        "--tuned", default=None, help="tuning.json of benchmarks.tune_dmpc: its DMPC in the figure"
    )
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tuner = Tuner(args.ssp, out, args.workers, args.scheduler)
    central = (f"controller.centralised={str(args.controller == 'centralised').lower()}",)
    t0 = time.perf_counter()

    prev = json.loads(Path(args.resume).read_text()) if args.resume else None
    if prev is None:
        passive_runs = tuner.sweep(
            "reach-passive", "Passive", [{"vehicle.road_seed": s} for s in (1, *SEED_CHECK)], seed=None
        )
        passive = dict(zip((1, *SEED_CHECK), passive_runs, strict=True))
    else:
        if prev["controller"] != args.controller:
            raise SystemExit(f"{args.resume}: a {prev['controller']} report, not {args.controller}")
        passive = {int(s): v for s, v in prev["passive"].items()}

    from scipy.stats import qmc

    cube = [encode_defaults(), *qmc.Sobol(len(DIMENSIONS), scramble=True, seed=5).random(args.samples)]
    if prev is None:
        runs = tuner.sweep(
            "reach-global", "SystemStructure", [decode(u) for u in cube], fixed=central, failures="skip"
        )
        points = [_point(u, r, passive[1]) for u, r in zip(cube, runs, strict=True)]
    else:
        points = prev["points"]

    best = {} if prev is None else dict(prev["best"])
    for scen in args.scenarios:
        if prev is None:
            start, m_start = max(((p, _score(p, scen)) for p in points), key=lambda x: x[1])
            u0, step, done, log0 = start["u"], args.step, 0, []
        else:  # go on where the previous search stopped
            b = prev["best"][scen]
            u0, m_start, log0, done = b["u"], b["worst_margin"], b["search"], len(b["search"])
            step = log0[-1]["step"] if log0[-1]["improved"] else log0[-1]["step"] / 2.0

        def evaluate(moves, r, scen=scen, done=done):
            res = tuner.sweep(
                f"reach-{scen}-round{done + r + 1}",
                "SystemStructure",
                [decode(v) for v in moves],
                fixed=central,
                scenarios=(scen,),
                failures="skip",
            )
            new = [_point(v, x, passive[1]) for v, x in zip(moves, res, strict=True)]
            points.extend(new)
            return [_score(p, scen) for p in new]

        u, m, log = coordinate_search(evaluate, u0, m_start, args.rounds, step=step)
        for entry in log:
            entry["round"] += done
        found = next(p for p in points if p["u"] == list(map(float, u)) and scen in p["reductions"])
        red = found["reductions"][scen]
        best[scen] = {
            "u": found["u"],
            "parameters": found["parameters"],
            "worst_margin": m,
            "binding": binding(red, scen),
            "reductions": red,
            "global_best": m_start if prev is None else prev["best"][scen]["global_best"],
            "search": log0 + log,
        }

    seeds = {}
    for s in SEED_CHECK:
        old = [] if prev is None else prev["seeds"][str(s)]["points"]
        design = cube[: SEED_DESIGN + 1] + [np.array(best[scen]["u"]) for scen in best]
        design = [u for u in design if not any(p["u"] == list(map(float, u)) for p in old)]
        res = (
            tuner.sweep(
                f"reach-seed{s}" + ("" if prev is None else f"-{len(old)}"),
                "SystemStructure",
                [decode(u) for u in design],
                seed=s,
                fixed=central,
                scenarios=("const_20",),
                failures="skip",
            )
            if design
            else []
        )
        pts = old + [_point(u, x, passive[s]) for u, x in zip(design, res, strict=True)]
        margins = [_score(p, "const_20", ROBUST_BAND) for p in pts]
        i = int(np.argmax(margins))
        seeds[s] = {
            "best_worst_margin": margins[i],
            "binding": binding(pts[i]["reductions"]["const_20"], "const_20"),
            "best_reductions": pts[i]["reductions"]["const_20"],
            "best_parameters": pts[i]["parameters"],
            "max_pitch": max(p["reductions"]["const_20"]["pitch_rms"] for p in pts if p["reductions"]),
            "points": pts,
        }

    report = {
        "controller": args.controller,
        "dimensions": list(DIMENSIONS),
        "ref_span": REF_SPAN,
        "samples": args.samples,
        "passive": passive,
        "points": points,
        "best": best,
        "seeds": seeds,
        "runs": tuner.runs + (prev["runs"] if prev else 0),
        "batches": (prev["batches"] if prev else []) + tuner.batches,
        "wall_s": round(time.perf_counter() - t0 + (prev["wall_s"] if prev else 0.0), 1),
    }
    tuned = None
    if args.tuned:
        tuned = json.loads(Path(args.tuned).read_text())["seeds"]["1"]["dmpc_red"]
    (out / "reach.json").write_text(json.dumps(report, indent=1, default=float))
    others = [json.loads(Path(f).read_text()) for f in args.compare]
    write_report(report, out, tuned, others)
    print(f"wrote {out}/ (reach.json, reach.md, reach.png): {tuner.runs} runs, {report['wall_s']} s")
    return 0


def write_report(report: dict, out: Path, tuned: dict | None = None, others=()) -> None:
    """``reach.md`` and ``reach.png`` from a ``reach.json`` report (``others``: more reports,
    e.g. the other controller's, drawn in the same figure)."""
    lines = [
        f"# The {report['controller']} MPC's reach",
        "",
        f"{report['runs']} co-simulations in {report['wall_s']:.0f} s wall; "
        f"{len(report['points'])} parameter points on seed 1 "
        f"({report['samples']} Sobol + defaults + searches). "
        "Worst margin = min over the six metrics of (reduction − the paper's DMPC reduction), points; "
        "≥ 0: every target met.",
        "",
        "| table, seed | best worst margin | binding metric | bva | SD | TDL | roll | pitch | RE |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for scen, b in report["best"].items():
        r = b["reductions"]
        lines.append(
            f"| {scen}, seed 1 | {b['worst_margin']:+.1f} | {b['binding']} | "
            + " | ".join(f"{r[k]:+.1f}" for k in KEYS)
            + " |"
        )
    for s, d in report["seeds"].items():
        r = d["best_reductions"]
        lines.append(
            f"| const_20, seed {s} (targets − {ROBUST_BAND:g}) | {d['best_worst_margin']:+.1f} | "
            f"{d['binding']} | " + " | ".join(f"{r[k]:+.1f}" for k in KEYS) + " |"
        )
    lines += [
        "",
        "Targets: "
        + "; ".join(
            f"{scen}: " + ", ".join(f"{k.split('_')[0]} ≥ {t:+.1f}" for k, t in TARGETS[scen].items())
            for scen in TARGETS
        ),
        "",
    ]
    lines += [
        "Per metric, over every point of seed 1: the largest reduction among the points whose other "
        "five meet their targets, and the best worst margin of the other five among the points "
        "that meet this one's target.",
        "",
        "| table | metric | target | best with the other five met | best margin of the others with it met |",
        "|---|---|---|---|---|",
    ]
    for scen in TARGETS:
        reds = [p["reductions"][scen] for p in report["points"] if scen in p["reductions"]]
        for k in KEYS:
            with_others = [r[k] for r in reds if worst_margin(r, scen, skip=k) >= 0]
            with_it = [worst_margin(r, scen, skip=k) for r in reds if r[k] >= TARGETS[scen][k]]
            a = f"{max(with_others):+.1f}" if with_others else "none"
            b = f"{max(with_it):+.1f}" if with_it else "none"
            lines.append(f"| {scen} | {k} | {TARGETS[scen][k]:+.1f} | {a} | {b} |")
    lines.append("")
    for scen, b in report["best"].items():
        lines.append(
            f"Best point, {scen}: "
            + ", ".join(f"{k.split('.')[1]} = {v:.4g}" for k, v in b["parameters"].items())
        )
    (out / "reach.md").write_text("\n".join(lines) + "\n")
    plot_reach([report, *others], out / "reach.png", tuned)


def plot_reach(reports: list[dict], path: Path, tuned: dict | None = None) -> None:
    """Per table, one panel per metric: its reduction (x) against the worst margin of the other
    five (y) over every point each report evaluated, each report's front joined; the target at
    (target, 0); the tuned DMPC (``tuned``: its reductions per scenario) as a square."""
    from orchestrator.study.plots import figure

    fig = figure(figsize=(3.6 * len(KEYS), 3.6 * len(TARGETS)))
    axes = fig.subplots(len(TARGETS), len(KEYS), squeeze=False)
    styles = (("0.55", "C0"), ("#f2b279", "C1"))
    for row, scen in enumerate(TARGETS):
        for col, k in enumerate(KEYS):
            ax = axes[row, col]
            low, left, right = -5.0, TARGETS[scen][k] - 10.0, TARGETS[scen][k] + 10.0
            for report, (dots, line) in zip(reports, styles, strict=False):
                reds = [p["reductions"][scen] for p in report["points"] if scen in p["reductions"]]
                pts = np.array([[r[k], worst_margin(r, scen, skip=k)] for r in reds])
                ax.scatter(pts[:, 0], pts[:, 1], s=7, color=dots)
                front = pts[pareto_mask(pts)]
                front = front[np.argsort(front[:, 0])]
                ax.plot(
                    front[:, 0],
                    front[:, 1],
                    "o-",
                    ms=3,
                    lw=1.2,
                    color=line,
                    label=f"{report['controller']}: front",
                )
                low = min(low, np.percentile(pts[:, 1], 40))
                left = min(left, np.percentile(pts[:, 0], 15) - 5.0)
                right = max(right, pts[:, 0].max() + 5.0)
            if tuned is not None:
                ax.plot(
                    tuned[scen][k],
                    worst_margin(tuned[scen], scen, skip=k),
                    "s",
                    color="C2",
                    ms=7,
                    label="tuned DMPC",
                )
            ax.plot(TARGETS[scen][k], 0.0, "*", color="C3", ms=13, label="paper's DMPC")
            ax.axvline(TARGETS[scen][k], color="C3", lw=0.7, ls=":")
            ax.axhline(0.0, color="C3", lw=0.7, ls=":")
            ax.set_xlabel(f"{LABELS[k].split(' (')[0]} reduction (%)", fontsize=8)
            if col == 0:
                ax.set_ylabel(f"{scen}: worst margin of the other five (points)", fontsize=8)
            ax.grid(True, alpha=0.3)
            ax.set_ylim(max(-40.0, low), 5.0)
            ax.set_xlim(left, right)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle(
        "Every point a coupled co-simulation (EMC on, seed 1). A target is met together with the other "
        "five only by a point at or above-right of the star",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    sys.exit(main())
