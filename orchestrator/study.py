"""The paper's study (``iwm-cosim paper``, ``make run``): the runs behind the paper's Figures 4–7,
15–16 and Tables 1–2, from the co-simulation of the SSP, with tables, figures and findings.

- the motor's UEF characteristic (:mod:`orchestrator.characteristic`);
- constant 20 m/s on class B, every variant, with and without EMC (Fig. 4, Table 2);
- the 0–5 m/s acceleration, every variant with EMC, and passive without EMC (Figs. 6–7, 15,
  Table 1).

Every number in the outputs comes from these runs; the paper's published values are printed
beside them, labelled as the paper's, for comparison only. Runs go to a process pool (each
worker loads its own FMUs), so the results do not depend on the number of workers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from .jsonio import write_json
from .metrics import METRIC_KEYS, percent_change, signal_rms
from .observer import write_csv, write_parquet

__all__ = ["Job", "PAPER_TABLE_1", "PAPER_TABLE_2", "paper_study", "controller_table"]

# The paper's Tables 1 and 2 (values in the paper's units: m/s², cm, N, rad, rad, mm), printed
# beside ours for comparison only; nothing here is an input to the simulation.
PAPER_TABLE_1 = {  # uniform acceleration 0-5 m/s: passive, PID, DMPC
    "bva_rms": (0.2036, 0.1927, 0.1748),
    "sd_rms": (0.2958, 0.2526, 0.2366),
    "tdl_rms": (139.5, 132.2, 148.4),
    "roll_rms": (0.0027, 0.0022, 0.0018),
    "pitch_rms": (0.0027, 0.0023, 0.0021),
    "re_rms": (0.1542, 0.1566, 0.1360),
}
PAPER_TABLE_2 = {  # constant 20 m/s
    "bva_rms": (0.6202, 0.5719, 0.5513),
    "sd_rms": (0.7319, 0.6039, 0.5614),
    "tdl_rms": (392.9, 390.5, 382.7),
    "roll_rms": (0.0054, 0.0038, 0.0035),
    "pitch_rms": (0.0018, 0.0015, 0.0013),
    "re_rms": (0.1785, 0.1750, 0.1695),
}
# metric -> (label, unit shown, factor from SI to it)
DISPLAY = {
    "bva_rms": ("Body acceleration", "m/s²", 1.0),
    "sd_rms": ("Suspension deflection", "cm", 100.0),
    "tdl_rms": ("Tyre dynamic load", "N", 1.0),
    "roll_rms": ("Body roll angle", "rad", 1.0),
    "pitch_rms": ("Body pitch angle", "rad", 1.0),
    "re_rms": ("Relative eccentricity", "mm", 1000.0),
}
CONTROLLERS = (("Passive", "passive"), ("Pid", "PID"), ("SystemStructure", "DMPC"))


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


def controller_table(results: dict[str, dict], scenario: str, paper: dict) -> list[dict]:
    """Rows of the paper's Table 1/2 layout from our runs: per metric the passive, PID and DMPC
    values (paper units), the per-cent *decrease* against passive, and the paper's values."""
    rows = []
    runs = {name: results.get(f"{scenario}_{v}_emc_on") for v, name in CONTROLLERS}
    base = runs["passive"]
    for key in METRIC_KEYS:
        label, unit, factor = DISPLAY[key]
        row = {"metric": label, "unit": unit, "key": key}
        for name, r in runs.items():
            value = r["metrics"].get(key) if r and r["status"] == "ok" else None
            row[name] = value * factor if value is not None else None
            if name != "passive" and value is not None and base and base["status"] == "ok":
                row[f"{name}_decrease_pct"] = -percent_change({key: value}, {key: base["metrics"][key]})[key]
        for i, name in enumerate(("passive", "PID", "DMPC")):
            row[f"paper_{name}"] = paper[key][i]
        p = paper[key]
        row["paper_PID_decrease_pct"] = 100 * (p[0] - p[1]) / p[0]
        row["paper_DMPC_decrease_pct"] = 100 * (p[0] - p[2]) / p[0]
        rows.append(row)
    return rows


def _fmt(x, spec=".4g") -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _markdown_controller_table(rows: list[dict], title: str) -> str:
    head = (
        "| metric | passive | PID | PID ↓ | DMPC | DMPC ↓ | paper passive | paper PID ↓ | paper DMPC ↓ |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    lines = [f"### {title}", "", head]
    for r in rows:
        lines.append(
            f"| {r['metric']} ({r['unit']}) | {_fmt(r.get('passive'))} | {_fmt(r.get('PID'))} | "
            f"{_fmt(r.get('PID_decrease_pct'), '.1f')} % | {_fmt(r.get('DMPC'))} | "
            f"{_fmt(r.get('DMPC_decrease_pct'), '.1f')} % | {_fmt(r['paper_passive'])} | "
            f"{r['paper_PID_decrease_pct']:.1f} % | {r['paper_DMPC_decrease_pct']:.1f} % |"
        )
    lines.append("")
    lines.append("↓ = reduction against passive (negative: worse). Ours: co-simulation, EMC on.")
    return "\n".join(lines)


def emc_table(results: dict[str, dict], variants: list[str]) -> list[dict]:
    """const_20: each variant's metrics with and without EMC and the change EMC makes (%)."""
    rows = []
    for v in variants:
        on, off = results.get(f"const_20_{v}_emc_on"), results.get(f"const_20_{v}_emc_off")
        if not (on and off and on["status"] == off["status"] == "ok"):
            continue
        change = percent_change(on["metrics"], off["metrics"])
        for key in METRIC_KEYS:
            label, unit, factor = DISPLAY[key]
            rows.append(
                {
                    "variant": v,
                    "metric": label,
                    "unit": unit,
                    "emc_off": off["metrics"][key] * factor,
                    "emc_on": on["metrics"][key] * factor,
                    "change_pct": change[key],
                }
            )
        uef = [signal_rms(r["recording"], "uef_fl.force", r.get("window")) for r in (off, on)]
        rows.append(
            {
                "variant": v,
                "metric": "UEF, front left",
                "unit": "N",
                "emc_off": uef[0],
                "emc_on": uef[1],
                "change_pct": 100 * (uef[1] - uef[0]) / uef[0] if uef[0] else None,
            }
        )
    return rows


def _markdown_emc_table(rows: list[dict]) -> str:
    lines = [
        "### EMC on against EMC off, constant 20 m/s",
        "",
        "| variant | metric | EMC off | EMC on | change |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        name = dict(CONTROLLERS).get(r["variant"], r["variant"])
        lines.append(
            f"| {name} | {r['metric']} ({r['unit']}) | {_fmt(r['emc_off'])} | "
            f"{_fmt(r['emc_on'])} | {_fmt(r['change_pct'], '+.1f')} % |"
        )
    return "\n".join(lines)


def findings(results: dict[str, dict], t1: list[dict], t2: list[dict], emc_rows: list[dict]) -> list[str]:
    """Plain sentences from the numbers (no number here is typed in)."""
    out = []
    passive = [r for r in emc_rows if r["variant"] == "Passive"]
    by = {r["metric"]: r for r in passive}
    if by:
        re_, bva, tdl = by["Relative eccentricity"], by["Body acceleration"], by["Tyre dynamic load"]
        out.append(
            f"At 20 m/s the EMC raises the relative eccentricity RMS by {re_['change_pct']:.0f} % "
            f"({re_['emc_off']:.3f} → {re_['emc_on']:.3f} mm), while body acceleration changes by "
            f"{bva['change_pct']:+.1f} % and tyre dynamic load by {tdl['change_pct']:+.1f} % "
            "(paper, section 3.1: RE and UEF much higher, the rest nearly unchanged)."
        )
    on, off = results.get("accel_0_5_Passive_emc_on"), results.get("accel_0_5_Passive_emc_off")
    if on and off and on["status"] == off["status"] == "ok":
        c = percent_change(on["metrics"], off["metrics"])
        out.append(
            f"In the 0–5 m/s acceleration the EMC raises RE RMS by {c['re_rms']:.0f} % and body "
            f"acceleration RMS by {c['bva_rms']:+.1f} % (paper, section 3.2: both deteriorate "
            "sharply, around 1.5–2.5 s, where the motor's 2·f_e force crosses the stator–rotor mode)."
        )
    for rows, name in ((t2, "20 m/s"), (t1, "0–5 m/s")):
        if not rows or rows[0].get("DMPC") is None:
            continue
        beats = [
            r["metric"] for r in rows if r.get("DMPC_decrease_pct", -1e9) > r.get("PID_decrease_pct", 1e9)
        ]
        meets = [
            r["metric"]
            for r in rows
            if r["key"] != "tdl_rms"
            and r.get("DMPC_decrease_pct", -1e9) >= r["paper_DMPC_decrease_pct"] - 1e-9
        ]
        tdl = next(r for r in rows if r["key"] == "tdl_rms")
        out.append(
            f"{name}: DMPC beats PID on {len(beats)} of {len(rows)} metrics ({', '.join(beats) or 'none'}); "
            f"it reaches the paper's DMPC reduction on {len(meets)} of {len(rows) - 1} "
            f"({', '.join(meets) or 'none'}); tyre dynamic load changes by "
            f"{-tdl.get('DMPC_decrease_pct', math.nan):+.1f} %."
        )
    return out


def _figure_emc(results: dict, scenario: str, path: Path, title: str) -> Path | None:
    """Paper Fig. 4 / 6–7: passive with and without EMC, front left."""
    on, off = results.get(f"{scenario}_Passive_emc_on"), results.get(f"{scenario}_Passive_emc_off")
    if not (on and off):
        return None
    panels = [
        ("vehicle.ecc_fl", "relative eccentricity", "mm", 1e3),
        ("uef_fl.force", "UEF", "N", 1.0),
        ("vehicle.az", "body vertical acceleration", "m/s²", 1.0),
        ("vehicle.susp_defl_fl", "suspension deflection", "cm", 100.0),
        ("vehicle.tire_load_fl", "tyre dynamic load", "N", 1.0),
        ("vehicle.roll", "body roll angle", "rad", 1.0),
        ("vehicle.pitch", "body pitch angle", "rad", 1.0),
    ]
    return _panels(path, title, panels, [("with UEF", on["recording"]), ("without UEF", off["recording"])])


def _figure_controllers(results: dict, scenario: str, path: Path, title: str) -> Path | None:
    """Paper Figs. 15–16: passive, PID and DMPC, EMC on."""
    runs = [(label, results.get(f"{scenario}_{v}_emc_on")) for v, label in CONTROLLERS]
    runs = [(label, r["recording"]) for label, r in runs if r and r["status"] == "ok"]
    if len(runs) < 2:
        return None
    panels = [
        ("vehicle.az", "body vertical acceleration", "m/s²", 1.0),
        ("vehicle.susp_defl_fl", "suspension deflection", "cm", 100.0),
        ("vehicle.tire_load_fl", "tyre dynamic load", "N", 1.0),
        ("vehicle.roll", "body roll angle", "rad", 1.0),
        ("vehicle.pitch", "body pitch angle", "rad", 1.0),
        ("vehicle.ecc_fl", "relative eccentricity", "mm", 1e3),
    ]
    return _panels(path, title, panels, runs)


def _panels(path: Path, title: str, panels, series) -> Path:
    from .plots import figure

    fig = figure(figsize=(9, 1.8 * len(panels) + 0.6))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
    for ax, (col, name, unit, factor) in zip(axes[:, 0], panels, strict=True):
        for label, df in series:
            if col in df.columns:
                ax.plot(df.index, df[col] * factor, lw=0.7, label=label)
        ax.set_ylabel(f"[{unit}]")
        ax.set_title(name + (" (front left)" if col.endswith("_fl") else ""), fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, ncol=len(series), loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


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
        _figure_emc(
            results, "const_20", out / "fig4_const_20_with_without_uef.png", "constant 20 m/s, passive"
        ),
        _figure_emc(
            results, "accel_0_5", out / "fig6_7_accel_0_5_with_without_uef.png", "0–5 m/s at 1 m/s², passive"
        ),
        _figure_controllers(results, "accel_0_5", out / "fig15_accel_0_5_controllers.png", "0–5 m/s, EMC on"),
        _figure_controllers(
            results, "const_20", out / "fig16_const_20_controllers.png", "constant 20 m/s, EMC on"
        ),
    ]
    md = [
        "# iwm-cosim: the paper's study",
        "",
        f"SSP `{ssp}`; {'quick run (3 s of const_20)' if quick else 'full runs'}; "
        f"{time.perf_counter() - start:.0f} s wall.",
        "",
        _markdown_controller_table(t2, "Table 2: constant 20 m/s (class B)"),
        "",
        _markdown_controller_table(t1, "Table 1: uniform acceleration 0–5 m/s"),
        "",
        _markdown_emc_table(emc_rows),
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
