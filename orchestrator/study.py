"""The paper's study (``iwm-cosim paper``, ``make run``): the runs behind the paper's Figures 4–7,
15–16 and Tables 1–2, from the co-simulation of the SSP; the tables are made by
:mod:`orchestrator.report`, the figures by :mod:`orchestrator.figures`, the findings by
:mod:`orchestrator.findings`.

- the motor's UEF characteristic (:mod:`orchestrator.characteristic`);
- constant 20 m/s on class B, every variant, with and without EMC (Fig. 4, Table 2);
- the 0–5 m/s acceleration, every variant with EMC, and passive without EMC (Figs. 6–7, 15,
  Table 1).

Every number in the outputs comes from these runs; the paper's published values are printed
beside them, labelled as the paper's, for comparison only. Runs go to a process pool (each
worker loads its own FMUs), so the results do not depend on the number of workers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from .figures import figure_controllers, figure_emc
from .findings import findings
from .jsonio import write_json
from .observer import write_csv, write_parquet
from .report import (
    PAPER_TABLE_1,
    PAPER_TABLE_2,
    controller_table,
    emc_table,
    markdown_controller_table,
    markdown_emc_table,
)

__all__ = [
    "Job",
    "PAPER_TABLE_1",
    "PAPER_TABLE_2",
    "paper_study",
    "controller_table",
    "emc_table",
    "findings",
    "jobs_for",
]


@dataclass(frozen=True)
class Job:
    """One co-simulation run of the study."""

    variant: str
    scenario: str
    emc: bool
    stop_time: float | None = None

    @property
    def key(self) -> str:
        return f"{self.scenario}_{self.variant}_emc_{'on' if self.emc else 'off'}"


def _run_job(ssp: str, job: Job) -> dict:
    from .runs import run

    r = run(ssp, variant=job.variant, scenario=job.scenario, emc=job.emc, stop_time=job.stop_time)
    return {
        "job": job,
        "status": r.status,
        "error": r.error,
        "metrics": r.metrics,
        "window": r.window,
        "wall_s": r.wall_s,
        "steps": r.steps,
        "recording": r.recording,
    }


def jobs_for(variants: list[str], *, quick: bool) -> list[Job]:
    """The study's runs for the variants an SSP has (``quick``: 3 s of const_20)."""
    const_stop = 3.0 if quick else None
    jobs = [Job(v, "const_20", emc, const_stop) for v in variants for emc in (True, False)]
    jobs += [Job(v, "accel_0_5", True) for v in variants]
    if "Passive" in variants:
        jobs.append(Job("Passive", "accel_0_5", False))
    return jobs


def paper_study(
    ssp: str | Path,
    out: str | Path,
    *,
    quick: bool = False,
    workers: int = 2,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Run the study and write ``out``: ``uef/`` (characteristic), ``runs/<key>.parquet|.csv``,
    ``tables.md``, ``tables.json``, ``findings.md`` and the figures. Returns the report."""
    from . import characteristic
    from .ssp import open_ssp, variants

    say = log or (lambda _m: None)
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    archive, _ = open_ssp(ssp)
    with archive:
        available = variants(archive)
    start = time.perf_counter()
    characteristic.run(out / "uef")
    jobs = jobs_for(available, quick=quick)
    say(f"paper study: {len(jobs)} runs of {', '.join(available)} on {max(1, workers)} worker(s)")
    results: dict[str, dict] = {}
    with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = [(job, pool.submit(_run_job, str(ssp), job)) for job in jobs]
        for job, fut in futures:
            res = fut.result()
            results[job.key] = res
            write_parquet(res["recording"], out / "runs" / f"{job.key}.parquet")
            write_csv(res["recording"], out / "runs" / f"{job.key}.csv")
            say(f"  {job.key}: {res['status']}, {res['steps']} steps in {res['wall_s']:.1f} s")
    t1 = controller_table(results, "accel_0_5", PAPER_TABLE_1)
    t2 = controller_table(results, "const_20", PAPER_TABLE_2)
    emc_rows = emc_table(results, available)
    facts = findings(results, t1, t2, emc_rows)
    figures = [
        figure_emc(
            results, "const_20", out / "fig4_const_20_with_without_uef.png", "constant 20 m/s, passive"
        ),
        figure_emc(
            results, "accel_0_5", out / "fig6_7_accel_0_5_with_without_uef.png", "0–5 m/s at 1 m/s², passive"
        ),
        figure_controllers(results, "accel_0_5", out / "fig15_accel_0_5_controllers.png", "0–5 m/s, EMC on"),
        figure_controllers(
            results, "const_20", out / "fig16_const_20_controllers.png", "constant 20 m/s, EMC on"
        ),
    ]
    md = [
        "# iwm-cosim: the paper's study",
        "",
        f"SSP `{ssp}`; {'quick run (3 s of const_20)' if quick else 'full runs'}; "
        f"{time.perf_counter() - start:.0f} s wall.",
        "",
        markdown_controller_table(t2, "Table 2: constant 20 m/s (class B)"),
        "",
        markdown_controller_table(t1, "Table 1: uniform acceleration 0–5 m/s"),
        "",
        markdown_emc_table(emc_rows),
    ]
    (out / "tables.md").write_text("\n".join(md) + "\n")
    (out / "findings.md").write_text("# Findings\n\n" + "\n".join(f"- {f}" for f in facts) + "\n")
    report = {
        "status": "ok" if all(r["status"] == "ok" for r in results.values()) else "failed",
        "table_1": t1,
        "table_2": t2,
        "emc": emc_rows,
        "findings": facts,
        "runs": {
            k: {kk: r[kk] for kk in ("status", "error", "metrics", "window", "wall_s", "steps")}
            for k, r in results.items()
        },
        "figures": [str(p) for p in figures if p is not None],
        "wall_s": time.perf_counter() - start,
    }
    write_json(out / "tables.json", report)
    report["markdown"] = "\n".join(md)
    return report
