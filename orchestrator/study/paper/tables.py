"""The paper study's tables: Tables 1 and 2 in the paper's layout (passive, PID, DMPC, and the
reductions, the paper's own values beside ours), the same comparison for every other scenario
(supplementary), and the EMC tables (with against without the electromechanical coupling: each
variant at 20 m/s, passive in the fishhook with its lateral metrics), as rows and as markdown.
The paper's published values here are for comparison only: nothing in them is an input to a simulation.
"""

from __future__ import annotations

import math

from orchestrator.study.metrics import EXTRA, METRIC_KEYS, METRICS, percent_change, signal_rms

__all__ = [
    "PAPER_TABLE_1",
    "PAPER_TABLE_2",
    "DISPLAY",
    "CONTROLLERS",
    "controller_table",
    "emc_table",
    "markdown_controller_table",
    "markdown_emc_table",
    "markdown_supplementary_table",
    "run_values",
    "TABLE_SCENARIOS_NAMES",
]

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


def _display(m) -> tuple[str, str, float]:
    return m.label, m.shown, m.scale


# metric -> (label, unit shown, factor from SI to it)
DISPLAY = {k: _display(METRICS[k]) for k in METRIC_KEYS}
UEF_DISPLAY = {"uef_rms": _display(EXTRA["uef_rms"])}
# the fishhook's lateral metrics (and the RCF's RMS, ours: the paper's Fig. 12 compares RMS)
DISPLAY_LATERAL = {
    k: _display(METRICS.get(k) or EXTRA[k]) for k in ("yaw_rate_rms", "sideslip_rms", "rcf_rms", "rcf_max")
}
#: the scenarios of the paper's Tables 1 and 2
TABLE_SCENARIOS_NAMES = ("accel_0_5", "const_20")
CONTROLLERS = (("Passive", "passive"), ("Pid", "PID"), ("SystemStructure", "DMPC"))


def run_values(res: dict | None) -> dict | None:
    """A run's metrics (SI) with ``uef_rms`` (N, front left) and, where recorded, ``rcf_rms``
    over the metrics' window, both from its recording; ``None`` for a missing or failed run."""
    if not res or res.get("status") != "ok" or not res.get("metrics"):
        return None
    out = dict(res["metrics"])
    rec, window = res.get("recording"), res.get("window")
    if rec is not None:
        if "uef_fl.force" in rec.columns:
            out["uef_rms"] = signal_rms(rec, "uef_fl.force", window)
        if "rcf_max" in out and "vehicle.rcf" in rec.columns:
            out["rcf_rms"] = signal_rms(rec, "vehicle.rcf", window)
    return out


def controller_table(results: dict[str, dict], scenario: str, paper: dict | None = None) -> list[dict]:
    """Rows of the paper's Table 1/2 layout from our runs: per metric the passive, PID and DMPC
    values (paper units), the per-cent *decrease* against passive, and the paper's values
    (``paper``; ``None``: a scenario the paper gives no table for)."""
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
        if paper is None:
            rows.append(row)
            continue
        for i, name in enumerate(("passive", "PID", "DMPC")):
            row[f"paper_{name}"] = paper[key][i]
        p = paper[key]
        row["paper_PID_decrease_pct"] = 100 * (p[0] - p[1]) / p[0]
        row["paper_DMPC_decrease_pct"] = 100 * (p[0] - p[2]) / p[0]
        rows.append(row)
    return rows


def _fmt(x, spec=".4g") -> str:
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def markdown_controller_table(rows: list[dict], title: str) -> str:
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


def emc_table(results: dict[str, dict], variants: list[str], scenario: str = "const_20") -> list[dict]:
    """Each variant's metrics in ``scenario`` with and without EMC and the change EMC makes (%):
    the six metrics, the UEF RMS (front left) and, in the fishhook, the lateral metrics."""
    rows = []
    display = {**DISPLAY, **UEF_DISPLAY, **DISPLAY_LATERAL}
    for v in variants:
        on = run_values(results.get(f"{scenario}_{v}_emc_on"))
        off = run_values(results.get(f"{scenario}_{v}_emc_off"))
        if not (on and off):
            continue
        change = percent_change(on, off)
        for key, (label, unit, factor) in display.items():
            if key in on and key in off:
                rows.append(
                    {
                        "variant": v,
                        "metric": label,
                        "key": key,
                        "unit": unit,
                        "emc_off": off[key] * factor,
                        "emc_on": on[key] * factor,
                        "change_pct": change[key],
                    }
                )
    return rows


def markdown_emc_table(rows: list[dict], title: str = "EMC on against EMC off, constant 20 m/s") -> str:
    lines = [
        f"### {title}",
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


def markdown_supplementary_table(results: dict[str, dict], scenarios: list[str]) -> str:
    """Our extension: the reductions of PID and DMPC against passive (EMC on) in every other
    scenario, one row per scenario, one column per metric."""
    head = " | ".join(f"{DISPLAY[k][0]}" for k in METRIC_KEYS)
    lines = [
        "### Supplementary: PID / DMPC reduction against passive in every other scenario (EMC on)",
        "",
        f"| scenario | {head} |",
        "|---|" + "---|" * len(METRIC_KEYS),
    ]
    for name in scenarios:
        rows = {r["key"]: r for r in controller_table(results, name)}
        pid = [_fmt(rows[k].get("PID_decrease_pct"), ".1f") for k in METRIC_KEYS]
        dmpc = [_fmt(rows[k].get("DMPC_decrease_pct"), ".1f") for k in METRIC_KEYS]
        cells = [f"{p} / {d} %" for p, d in zip(pid, dmpc, strict=True)]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Each cell: PID ↓ / DMPC ↓ (reduction of the RMS against passive; negative: worse)."]
    return "\n".join(lines)
