"""The paper's study (``iwm-cosim paper``, ``make run``): every run behind the paper's results
section (Figs. 4–12, 15–16, Tables 1–2), from the co-simulation of the SSP. The tables are made
by :mod:`orchestrator.study.paper.tables`, the figures by :mod:`orchestrator.study.paper.figures`,
the findings by :mod:`orchestrator.study.paper.findings`, the one page that shows them all (``report.md``) by
:mod:`orchestrator.study.paper.report`.

- the motor's UEF characteristic (:mod:`orchestrator.study.characteristic`);
- every scenario of the SSP (constant 5–20 m/s, the acceleration and deceleration phases, the
  fishhook): passive with and without EMC (Figs. 4–12), PID and DMPC with EMC (Tables 1–2 and the
  supplementary table); at 20 m/s also PID and DMPC without EMC (the EMC table).

Every number in the outputs comes from these runs; the paper's published values are printed
beside them, labelled as the paper's, for comparison only. Runs go to a process pool (each
worker loads its own FMUs), so the results do not depend on the number of workers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from orchestrator.core.jsonio import write_json
from orchestrator.core.observer import write_csv, write_parquet
from orchestrator.study.paper.tables import TABLE_SCENARIOS_NAMES

__all__ = ["Job", "QUICK_SPAN", "TABLE_SCENARIOS", "paper_study", "jobs_for", "scenario_objects"]

#: s of each run past its scenario's RMS window start in a quick study (``--quick``).
QUICK_SPAN = 1.0
#: The scenarios of the paper's Tables 1 and 2: every study runs them.
TABLE_SCENARIOS = TABLE_SCENARIOS_NAMES
CONTROLLED = ("Pid", "SystemStructure")


@dataclass(frozen=True)
class Job:
    """One co-simulation run of the study (``stop_time`` in s; ``None``: the scenario's)."""

    variant: str
    scenario: str
    emc: bool
    stop_time: float | None = None

    @property
    def key(self) -> str:
        return f"{self.scenario}_{self.variant}_emc_{'on' if self.emc else 'off'}"


def _run_job(ssp: str, job: Job) -> dict:
    from orchestrator.study.scenario_run import run

    r = run(ssp, variant=job.variant, scenario=job.scenario, emc=job.emc, stop_time=job.stop_time)
    return {
        "job": job,
        "status": r.status,
        "error": r.error,
        "metrics": r.metrics,
        "window": r.window,
        "wall_s": r.wall_s,
        "steps": r.steps,
        "stop_time": r.stop_time,
        "recording": r.recording,
        "provenance": r.provenance,
    }


def jobs_for(variants: list[str], scenarios: dict[str, object], *, span: float | None = None) -> list[Job]:
    """The study's runs for the variants and scenarios (name -> its
    :class:`fmus.models.scenario.Scenario`) of an SSP; ``span`` (s): stop each run that long
    after its scenario's RMS window opens (a quick study), else run the whole scenario."""

    def stop(name: str) -> float | None:
        if span is None:
            return None
        return min(scenarios[name].analysis_window()[0] + span, scenarios[name].duration)

    jobs = []
    for name in scenarios:
        if "Passive" in variants:
            jobs += [Job("Passive", name, emc, stop(name)) for emc in (True, False)]
        jobs += [Job(v, name, True, stop(name)) for v in CONTROLLED if v in variants]
        if name == "const_20":
            jobs += [Job(v, name, False, stop(name)) for v in CONTROLLED if v in variants]
    return jobs


def scenario_objects(archive, names: list[str] | None = None) -> dict[str, object]:
    """The vehicle scenarios of an SSP by name (``names``: those, plus the tables' scenarios)."""
    from orchestrator.core.errors import UserError
    from orchestrator.core.ssp.parameter_sets import list_scenarios, scenario_binding
    from orchestrator.study.scenarios import vehicle_scenario

    try:  # the paper's order where the names are the paper's
        from fmus.models.scenario import PAPER_SCENARIOS

        order = {n: i for i, n in enumerate(PAPER_SCENARIOS)}
    except ImportError:
        order = {}
    available = sorted(list_scenarios(archive), key=lambda n: (order.get(n, len(order)), n))
    wanted = available if names is None else [n for n in available if n in set(names) | set(TABLE_SCENARIOS)]
    for n in names or ():
        if n not in available:
            raise UserError(f"{archive.path}: no scenario {n!r}; scenarios: {', '.join(available)}")
    out = {}
    for n in wanted:
        s = vehicle_scenario({p.name: p.value for p in scenario_binding(archive, n).parameters})
        if s is not None:
            out[n] = s
    missing = [n for n in TABLE_SCENARIOS if n not in out]
    if missing:
        raise UserError(f"{archive.path}: the paper study needs the scenarios {', '.join(missing)}")
    return out


def _simulated(job: Job, scenarios: dict) -> float:
    return job.stop_time if job.stop_time is not None else scenarios[job.scenario].duration


def paper_study(
    ssp: str | Path,
    out: str | Path,
    *,
    quick: bool = False,
    workers: int = 2,
    log: Callable[[str], None] | None = None,
    scenarios: list[str] | None = None,
    span: float | None = None,
) -> dict:
    """Run the study and write ``out``: ``report.md`` (the page to open first), ``uef/``
    (characteristic), ``runs/<key>.parquet|.csv``, ``tables.md``, ``tables.json``,
    ``findings.md`` and the figures. ``quick``: each run stops :data:`QUICK_SPAN` s after its
    RMS window opens (``span`` s if given); ``scenarios``: only these (and the tables'). Returns
    the report."""
    from orchestrator.core.progress import Progress
    from orchestrator.core.ssp.read import open_ssp, variants
    from orchestrator.study import characteristic
    from orchestrator.study.paper.report import write_outputs

    say = log or (lambda _m: None)
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    archive, _ = open_ssp(ssp)
    with archive:
        available = variants(archive)
        scen = scenario_objects(archive, scenarios)
    if quick and span is None:
        span = QUICK_SPAN
    start = time.perf_counter()
    characteristic.run(out / "uef")
    jobs = jobs_for(available, scen, span=span)
    say(f"paper study: {len(jobs)} runs of {', '.join(available)} on {max(1, workers)} worker(s)")
    # one bar for the whole study, in simulated milliseconds, advanced as runs finish
    total_ms = round(1000 * sum(_simulated(j, scen) for j in jobs))
    progress, done_ms = Progress("paper", unit="ms"), 0
    results: dict[str, dict] = {}
    try:
        with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
            futures = {pool.submit(_run_job, str(ssp), job): job for job in jobs}
            for fut in as_completed(futures):
                job = futures[fut]
                res = fut.result()
                results[job.key] = res
                write_parquet(res["recording"], out / "runs" / f"{job.key}.parquet")
                write_csv(res["recording"], out / "runs" / f"{job.key}.csv")
                if res["status"] != "ok":
                    say(f"  {job.key}: {res['status']}: {res['error']}")
                done_ms += round(1000 * _simulated(job, scen))
                progress(done_ms, total_ms, done_ms / 1000)
    finally:
        progress.close()
    results = {j.key: results[j.key] for j in jobs}  # the jobs' order, not the finishing order
    wall = time.perf_counter() - start
    report = write_outputs(
        results,
        out,
        ssp=str(ssp),
        scenarios=scen,
        variants=available,
        quick=span is not None,
        span=span,
        wall_s=wall,
    )
    report["status"] = "ok" if all(r["status"] == "ok" for r in results.values()) else "failed"
    write_json(out / "tables.json", {k: v for k, v in report.items() if k != "markdown"})
    return report
