"""The paper study's outputs from its results: the figures, ``tables.md``, ``findings.md`` and
``report.md``, the one page a reader opens first (every table, every figure embedded by a relative
link, the findings with their verdicts and rules, and where our model and the paper disagree)."""

from __future__ import annotations

from pathlib import Path

from orchestrator.core.files import write_atomic
from orchestrator.study.paper.figures import PANELS, figure_controllers, figure_emc, figure_rms, figure_steer
from orchestrator.study.paper.findings import (
    ACCEL,
    CONST,
    DECEL,
    RESONANCE,
    _peak_time,
    findings,
    markdown_findings,
)
from orchestrator.study.paper.tables import (
    PAPER_TABLE_1,
    PAPER_TABLE_2,
    TABLE_SCENARIOS_NAMES,
    controller_table,
    emc_table,
    markdown_controller_table,
    markdown_emc_table,
    markdown_supplementary_table,
)

__all__ = ["FIGURES", "write_outputs"]

LATERAL = ("vehicle.yaw_rate", "vehicle.sideslip", "vehicle.rcf")
FISHHOOK_BODY = (
    tuple(s for s in PANELS if s not in ("vehicle.ecc_fl", "uef_fl.force") and s not in LATERAL) + LATERAL
)
#: file -> caption, in the report's order
FIGURES = {
    "fig4_const_20_with_without_uef.png": "Fig. 4: constant 20 m/s, passive, with and without UEF.",
    "fig5_const_speed_rms.png": "Fig. 5: RMS against constant speed 5–20 m/s, with and without UEF.",
    "fig6_7_accel_0_5_with_without_uef.png": "Figs. 6–7: 0–5 m/s at 1 m/s², passive, with and without UEF.",
    "fig8_accel_phases_rms.png": "Fig. 8: RMS per acceleration phase (1 m/s²), with and without UEF.",
    "fig9_decel_phases_rms.png": "Fig. 9: RMS per deceleration phase (1 m/s²), with and without UEF.",
    "fig10_fishhook_steer.png": "Fig. 10: the fishhook's front-wheel angle at 20 m/s.",
    "fig11_fishhook_re_uef.png": "Fig. 11: fishhook, RE and UEF (front left), with and without UEF.",
    "fig12_fishhook_response.png": "Fig. 12: fishhook, body and lateral response, with and without UEF.",
    "fig15_accel_0_5_controllers.png": "Fig. 15: 0–5 m/s, passive / PID / DMPC, with UEF.",
    "fig16_const_20_controllers.png": "Fig. 16: constant 20 m/s, passive / PID / DMPC, with UEF.",
}


def _figures(results: dict, out: Path, scenarios: dict) -> dict[str, Path | None]:
    f = list(FIGURES)

    def rms(k: int, names, labels: list[str], xlabel: str, title: str) -> Path | None:
        return figure_rms(results, list(names), labels, xlabel, out / f[k], title)

    made = {
        f[0]: figure_emc(results, "const_20", out / f[0], "constant 20 m/s, passive"),
        f[1]: rms(1, CONST, ["5", "10", "15", "20"], "speed [m/s]", "constant speed, class B, passive"),
        f[2]: figure_emc(results, "accel_0_5", out / f[2], "0–5 m/s at 1 m/s², passive"),
        f[3]: rms(
            3, ACCEL, ["0–5", "5–10", "10–15", "15–20"], "phase [m/s]", "uniform acceleration 1 m/s², passive"
        ),
        f[4]: rms(
            4, DECEL, ["20–15", "15–10", "10–5", "5–0"], "phase [m/s]", "uniform deceleration 1 m/s², passive"
        ),
        f[5]: None,
        f[6]: figure_emc(
            results,
            "fishhook_20",
            out / f[6],
            "fishhook at 20 m/s, passive",
            ("vehicle.ecc_fl", "uef_fl.force"),
        ),
        f[7]: figure_emc(results, "fishhook_20", out / f[7], "fishhook at 20 m/s, passive", FISHHOOK_BODY),
        f[8]: figure_controllers(results, "accel_0_5", out / f[8], "0–5 m/s, with UEF (EMC on)"),
        f[9]: figure_controllers(results, "const_20", out / f[9], "constant 20 m/s, with UEF (EMC on)"),
    }
    if "fishhook_20" in scenarios:
        r = results.get("fishhook_20_Passive_emc_on")
        rec = r["recording"] if r and r["status"] == "ok" else None
        made[f[5]] = figure_steer(
            scenarios["fishhook_20"], out / f[5], "fishhook at 20 m/s: front-wheel angle", rec
        )
    return made


def write_outputs(results, out, *, ssp, scenarios, variants, quick, span, wall_s) -> dict:
    """Write the figures, ``tables.md``, ``findings.md`` and ``report.md`` to ``out`` from the
    study's ``results`` (key -> run); return the report (tables, findings, runs, markdown)."""
    out = Path(out)
    t1 = controller_table(results, "accel_0_5", PAPER_TABLE_1)
    t2 = controller_table(results, "const_20", PAPER_TABLE_2)
    emc_rows = emc_table(results, variants)
    fish_rows = emc_table(results, ["Passive"], "fishhook_20")
    facts = findings(results, t1, t2)
    figs = _figures(results, out, scenarios)
    others = [n for n in scenarios if n not in TABLE_SCENARIOS_NAMES]
    tables = [
        markdown_controller_table(t2, "Table 2: constant 20 m/s (class B)"),
        markdown_controller_table(t1, "Table 1: uniform acceleration 0–5 m/s"),
        markdown_emc_table(emc_rows),
        markdown_emc_table(
            fish_rows, "Fishhook at 20 m/s: the change with EMC (passive), lateral metrics included"
        ),
        markdown_supplementary_table(results, others),
    ]
    mode = (
        f"quick study (each run stops {span:g} s after its RMS window opens: its numbers and verdicts "
        "rest on those short windows, not the scenarios' — run without --quick for the study)"
        if quick
        else "full runs"
    )
    made = study_provenance(ssp, results)
    head = f"SSP `{ssp}`{made['text']}; {mode}; {len(results)} runs, {wall_s:.0f} s wall."
    write_atomic(  # each file whole or not at all
        out / "tables.md", "# iwm-cosim: the paper's study\n\n" + head + "\n\n" + "\n\n".join(tables) + "\n"
    )
    fmd = markdown_findings(facts)
    write_atomic(out / "findings.md", "# Findings\n\n" + fmd + "\n")
    md = [
        "# iwm-cosim: the paper's study",
        "",
        head,
        "",
        "*With UEF* = EMC on: the motor's unbalanced electromagnetic force (UEF) acts on the wheel and "
        "the eccentricity it causes feeds back into it. *Without UEF* = EMC off: the same system with "
        "the UEF fed back as zero. Controllers: passive suspension, PID, DMPC (the paper's). Road: "
        "ISO 8608 class B. All values are RMS over each scenario's window (`iwm-cosim scenarios`); "
        "BVA body vertical acceleration, SD suspension deflection, TDL tyre dynamic load, RE relative "
        "(stator–rotor) eccentricity, RCF rollover critical factor; SD, TDL and RE pool the four "
        "corners in the tables, the figures' traces are the front left corner's.",
        "",
        "## Findings",
        "",
        fmd,
        "",
        "## Tables",
        "",
        "\n\n".join(tables),
        "",
        "## Figures",
        "",
    ]
    for name, caption in FIGURES.items():
        if figs.get(name) is not None:
            md += [f"### {caption}", "", f"![{caption}]({name})", ""]
        else:
            md += [f"### {caption}", "", "(not made: its runs are missing or failed)", ""]
    md += ["## Where our model and the paper disagree", "", *_deviations(results, facts)]
    failed = [k for k, r in results.items() if r["status"] != "ok"]
    if failed:
        md += ["", "## Failed runs", ""] + [f"- {k}: {results[k]['error']}" for k in failed]
    write_atomic(out / "report.md", "\n".join(md) + "\n")
    return {
        "table_1": t1,
        "table_2": t2,
        "emc": emc_rows,
        "fishhook_emc": fish_rows,
        "findings": facts,
        "provenance": made["record"],
        "runs": {
            k: {
                kk: r.get(kk)
                for kk in ("status", "error", "metrics", "window", "wall_s", "steps", "provenance")
            }
            for k, r in results.items()
        },
        "figures": [str(p) for p in figs.values() if p is not None],
        "wall_s": wall_s,
        "markdown": "\n".join(md),
    }


def study_provenance(ssp, results: dict) -> dict:
    """How the study was made, from its runs' records (each run keeps its own in ``runs``):
    ``record`` (the SSP, its hash, the tool's and libraries' versions) and ``text`` for the
    report's first line."""
    first = next((r["provenance"] for r in results.values() if r.get("provenance")), None)
    if not first:
        return {"record": {"ssp": str(ssp)}, "text": ""}
    keys = ("ssp_sha256", "tool", "version", "commit", "python", "fmpy", "pythonfmu")
    record = {"ssp": first["spec"]["ssp"], **{k: first.get(k) for k in keys}}
    commit = f", commit {record['commit'][:10]}" if record.get("commit") else ""
    text = f" (sha256 {record['ssp_sha256'][:12]}), {record['tool']} {record['version']}{commit}"
    return {"record": record, "text": text}


def results_change(on: dict, off: dict, key: str) -> float:
    """% change of metric ``key`` from run ``off`` to run ``on``."""
    return 100 * (on["metrics"][key] - off["metrics"][key]) / off["metrics"][key]


def _deviations(results, facts) -> list[str]:
    out = []
    r = results.get("accel_0_5_Passive_emc_on")
    t = _peak_time(r) if r and r["status"] == "ok" else None
    if t is not None:
        inside = RESONANCE[0] <= t <= RESONANCE[1]
        out.append(
            f"- **When the 0–5 m/s resonance peaks.** Here the RE (front left, with UEF) peaks at {t:.2f} s, "
            f"{'inside' if inside else 'outside'} the paper's {RESONANCE[0]:g}–{RESONANCE[1]:g} s "
            "(Figs. 6–7). "
            "The reason: the motor's force at twice the electrical frequency, 2·f_e ≈ 24.4·v Hz, crosses our "
            "≈69 Hz stator–rotor mode near 2.8 m/s, i.e. 2.8 s into the 1 m/s² ramp (docs/model.md); the "
            "paper's peak at 1.5–2.5 s (1.5–2.5 m/s) would need a mode of ≈37–61 Hz."
        )
    off = results.get("accel_0_5_Passive_emc_off")
    if t is not None and off and off["status"] == "ok" and "vehicle.az" in off["recording"].columns:
        near = [x["recording"]["vehicle.az"].abs() for x in (r, off)]
        near = [float(a[(a.index >= t - 0.3) & (a.index <= t + 0.3)].max()) for a in near]
        peak = [float(x["recording"]["vehicle.az"].abs().max()) for x in (r, off)]
        change = results_change(r, off, "bva_rms")
        out.append(
            "- **How much the 0–5 m/s body acceleration deteriorates.** The paper: its amplitude more than "
            f"doubles at the resonance. Here, within 0.3 s of the RE peak, the peak |BVA| goes "
            f"{near[1]:.3g} → {near[0]:.3g} m/s² (×{near[0] / near[1]:.1f}) with UEF; over the whole run "
            f"{peak[1]:.3g} → {peak[0]:.3g} m/s² and the RMS by {change:+.1f} %, as the resonance is short "
            "(finding 4 judges the RMS)."
        )
    out.append(
        "- **The paper's claims are checked as the paper states them.** Section 3.4 (the fishhook) says the "
        "lateral metrics are *nearly identical* with and without UEF; the finding checks that, not a rise "
        "of the yaw rate, sideslip or RCF."
    )
    out.append(
        "- **RCF.** The paper plots the rollover critical factor; we give its RMS and its maximum |RCF| over "
        "the window (the fishhook table)."
    )
    if any(f["verdict"] == "not run" for f in facts):
        out.append("- Some findings were not checked: this study did not run every scenario.")
    return out
