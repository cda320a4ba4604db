"""The paper study's findings: plain sentences generated from the numbers of the runs (no number
in them is typed in), each naming the paper's claim it checks."""

from __future__ import annotations

import math

from .metrics import percent_change

__all__ = ["findings"]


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
