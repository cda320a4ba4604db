"""Do the paper's Tables 1–2 findings depend on the road? The passive, PID and DMPC runs of both
tables (accel_0_5 and const_20, EMC on) on road seeds 1 … N, and on each seed the cells where
DMPC beats PID and reduces against passive.

``python -m benchmarks.study_table_seeds [SSP] [--seeds 1-10] [--workers 2] [--out DIR]``

Each run in its own worker process (``vehicle.road_seed`` set by ``--set``). Writes
``table_seeds.md`` and ``table_seeds.json``. What the README says of each seed is
:data:`README_CLAIM` (a test holds the README's sentence to it); the study exits 1 if its runs
say otherwise, so the sentence cannot go stale unnoticed. 60 runs, ≈2 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

__all__ = [
    "BVA_0_5",
    "BVA_MARGIN",
    "PITCH_20",
    "README_CLAIM",
    "cells",
    "main",
    "parse_seeds",
    "seed_tables",
    "stale",
]

BVA_0_5, PITCH_20 = ("accel_0_5", "bva_rms"), ("const_20", "pitch_rms")
#: what README.md says of road seeds 1-10: per seed, the cells of Tables 1-2 where DMPC does not
#: both reduce against passive and beat PID (none: all 12 met)
README_CLAIM = {
    1: [],
    2: [],
    3: [BVA_0_5],
    4: [],
    5: [BVA_0_5],
    6: [PITCH_20],
    7: [BVA_0_5],
    8: [BVA_0_5],
    9: [BVA_0_5],
    10: [],
}
#: points by which PID's 0-5 m/s body-acceleration reduction beats DMPC's where it does (README)
BVA_MARGIN = 0.4


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"1-10"`` or ``"1,4,7"``."""
    if "-" in text:
        lo, hi = (int(x) for x in text.split("-", 1))
        return tuple(range(lo, hi + 1))
    return tuple(int(x) for x in text.split(","))


def _run(args: tuple[str | None, str, str, int]) -> tuple[str, dict]:
    from orchestrator.study.scenario_run import run

    ssp, variant, scenario, seed = args
    r = run(ssp, variant=variant, scenario=scenario, overrides=[f"vehicle.road_seed={seed}"])
    return f"{scenario}_{variant}_emc_on", {"status": r.status, "error": r.error, "metrics": r.metrics}


def seed_tables(ssp: str | None, seeds, workers: int = 2, log=None) -> dict[int, dict[str, list[dict]]]:
    """Per seed, the rows of Tables 1 and 2 (:func:`orchestrator.study.paper.tables.controller_table`), by
    scenario. A failed run raises."""
    from orchestrator.study.paper.tables import CONTROLLERS, TABLE_SCENARIOS_NAMES, controller_table

    jobs = [(ssp, v, s, seed) for seed in seeds for s in TABLE_SCENARIOS_NAMES for v, _ in CONTROLLERS]
    out: dict[int, dict] = {}
    with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        done = list(pool.map(_run, jobs))
    for job, (key, res) in zip(jobs, done, strict=True):
        if res["status"] != "ok":
            raise RuntimeError(f"seed {job[3]}, {key}: {res['status']}: {res['error']}")
    for seed in seeds:
        results = {k: r for j, (k, r) in zip(jobs, done, strict=True) if j[3] == seed}
        out[seed] = {s: controller_table(results, s) for s in TABLE_SCENARIOS_NAMES}
        if log:
            log(f"seed {seed}: {len(cells(out[seed])['missed'])} cell(s) missed")
    return out


def cells(tables: dict[str, list[dict]]) -> dict:
    """The 12 cells of one seed's tables: per (scenario, metric) DMPC's and PID's decrease
    against passive (%), and the cells where DMPC does not both reduce and beat PID."""
    rows = {
        (s, r["key"]): (r["DMPC_decrease_pct"], r["PID_decrease_pct"]) for s, t in tables.items() for r in t
    }
    missed = sorted(k for k, (d, p) in rows.items() if not (d > 0 and d > p))
    return {"decrease": rows, "missed": missed}


def stale(tables: dict[int, dict[str, list[dict]]]) -> dict[int, tuple]:
    """The seeds whose runs leave what the README says of them (:data:`README_CLAIM`, the
    :data:`BVA_MARGIN`, never worse than passive): seed -> (measured, claimed)."""
    out = {}
    for seed, t in tables.items():
        c = cells(t)
        d, p = c["decrease"][BVA_0_5]
        worse = [k for k, (dmpc, _) in c["decrease"].items() if dmpc <= 0]
        if seed in README_CLAIM and c["missed"] != README_CLAIM[seed]:
            out[seed] = (c["missed"], README_CLAIM[seed])
        elif p - d >= BVA_MARGIN:
            out[seed] = (f"0-5 m/s bva: PID ahead by {p - d:.2f} points", f"< {BVA_MARGIN}")
        elif worse:
            out[seed] = (f"DMPC worse than passive on {worse}", "never worse than passive")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.study_table_seeds", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("ssp", nargs="?", default=None)
    ap.add_argument("--seeds", default="1-10", type=parse_seeds, help="e.g. 1-10 or 1,4,7")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/table_seeds")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tables = seed_tables(args.ssp, args.seeds, args.workers, log=lambda m: print(m, file=sys.stderr))
    lines = [
        "# Tables 1–2 on several road seeds: where DMPC beats PID and passive",
        "",
        "DMPC ↓ / PID ↓: reduction against passive (%), EMC on. A cell is met when DMPC ↓ > 0 and "
        "DMPC ↓ > PID ↓.",
        "",
        "| seed | cells met | cells missed (DMPC ↓ vs PID ↓) |",
        "|---|---|---|",
    ]
    summary = {}
    for seed, t in tables.items():
        c = cells(t)
        miss = "; ".join(
            f"{s} {k}: {c['decrease'][s, k][0]:+.2f} vs {c['decrease'][s, k][1]:+.2f}" for s, k in c["missed"]
        )
        lines.append(
            f"| {seed} | {len(c['decrease']) - len(c['missed'])}/{len(c['decrease'])} | {miss or '–'} |"
        )
        summary[seed] = {
            "missed": [list(k) for k in c["missed"]],
            "decrease": {f"{s}.{k}": list(v) for (s, k), v in c["decrease"].items()},
        }
    (out / "table_seeds.md").write_text("\n".join(lines) + "\n")
    (out / "table_seeds.json").write_text(json.dumps({"seeds": summary}, indent=1))
    print("\n".join(lines))
    stale_seeds = stale(tables)
    if stale_seeds:
        print(f"README_CLAIM is stale (seed: measured, claimed): {stale_seeds}")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
