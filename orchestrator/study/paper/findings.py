"""The paper study's findings: each claim of the paper's sections 3, 5 and 6 checked against the
runs, marked **holds** / **partly** / **does not hold** by a stated rule, with the numbers behind
it. Every verdict is a pure function of the results (no number here is typed in but the rules'
thresholds below and the paper's own published reductions)."""

from __future__ import annotations

import numpy as np

from orchestrator.study.metrics import EXTRA, METRIC_KEYS, METRICS, percent_change
from orchestrator.study.paper.tables import run_values

__all__ = ["MUCH", "LITTLE", "PAPER_MIN_REDUCTION", "RESONANCE", "findings", "markdown_findings", "verdict"]

#: % rise with EMC that counts as "much" / "sharply".
MUCH = 20.0
#: |% change| with EMC that counts as "little" / "nearly unchanged".
LITTLE = 5.0
#: s, where the paper's Figs. 6–7 put the 0–5 m/s deterioration.
RESONANCE = (1.5, 2.5)
#: The paper's DMPC reductions against passive (%), sections 5.3 and 6.
PAPER_MIN_REDUCTION = {
    "const_20": {"bva_rms": 11.1, "sd_rms": 23.3, "roll_rms": 35.2, "pitch_rms": 27.8, "re_rms": 5.0},
    "accel_0_5": {"bva_rms": 14.1, "sd_rms": 20.0, "roll_rms": 33.3, "pitch_rms": 22.2, "re_rms": 11.8},
}
CONST = ("const_5", "const_10", "const_15", "const_20")
ACCEL = ("accel_0_5", "accel_5_10", "accel_10_15", "accel_15_20")
DECEL = ("decel_20_15", "decel_15_10", "decel_10_5", "decel_5_0")
# the evidence's short names (the report's opening note spells them out)
SHORT = {k: METRICS[k].short for k in METRIC_KEYS} | {"uef_rms": EXTRA["uef_rms"].short}


def verdict(parts: list[bool]) -> str:
    """``holds`` if every part holds, ``does not hold`` if none, else ``partly``."""
    if parts and all(parts):
        return "holds"
    return "partly" if any(parts) else "does not hold"


def _change(results, scenario, variant="Passive"):
    on = run_values(results.get(f"{scenario}_{variant}_emc_on"))
    off = run_values(results.get(f"{scenario}_{variant}_emc_off"))
    return (percent_change(on, off), on, off) if on and off else (None, on, off)


def _changes(results, names) -> dict:
    """Each run of ``names`` that has its EMC-off twin: its metrics' per-cent changes with EMC."""
    ch = {n: _change(results, n)[0] for n in names}
    return {n: c for n, c in ch.items() if c}


def _pct(changes: dict, keys) -> str:
    return ", ".join(f"{SHORT[k]} {changes[k]:+.1f} %" for k in keys if changes.get(k) is not None)


def _row(section, claim, rule, parts, evidence) -> dict:
    met = f" [{sum(parts)} of {len(parts)} parts of the rule met]"
    return {
        "section": section,
        "claim": claim,
        "rule": rule,
        "verdict": verdict(parts),
        "evidence": evidence + met,
    }


def _missing(section, claim, rule, what) -> dict:
    what = what if isinstance(what, str) else ", ".join(what)
    return {
        "section": section,
        "claim": claim,
        "rule": rule,
        "verdict": "not run",
        "evidence": f"no runs of {what}",
    }


def _constant(results):
    claim = "At constant speed the EMC raises RE and the UEF much, the other vertical metrics little."
    rule = f"RE and UEF RMS rise ≥ {MUCH:g} % at every speed; every other metric |change| ≤ {LITTLE:g} %."
    if not (ch := _changes(results, CONST)):
        return _missing("3.1", claim, rule, CONST)
    others = [k for k in METRIC_KEYS if k != "re_rms"]
    a = all(c["re_rms"] >= MUCH and c.get("uef_rms", -1e9) >= MUCH for c in ch.values())
    b = all(abs(c[k]) <= LITTLE for c in ch.values() for k in others)
    ev = "; ".join(f"{n}: {_pct(c, ['re_rms', 'uef_rms', *others])}" for n, c in ch.items())
    return _row("3.1", claim, rule, [a, b], ev)


def _tyre_load(results):
    claim = "At constant speed the tyre dynamic load with EMC is slightly lower than without (Fig. 5)."
    rule = f"TDL RMS changes with EMC by between −{LITTLE:g} % and 0 % at every speed."
    if not (ch := _changes(results, CONST)):
        return _missing("3.1", claim, rule, CONST)
    parts = [-LITTLE <= c["tdl_rms"] < 0 for c in ch.values()]
    return _row(
        "3.1", claim, rule, parts, "; ".join(f"{n}: TDL {c['tdl_rms']:+.1f} %" for n, c in ch.items())
    )


def _growth(results):
    claim = "RE and the UEF grow with speed (EMC on)."
    rule = "RE and UEF RMS (passive, with UEF) rise from each speed to the next, 5 → 20 m/s."
    on = [(n, run_values(results.get(f"{n}_Passive_emc_on"))) for n in CONST]
    on = [(n, v) for n, v in on if v]
    if len(on) < 2:
        return _missing("3.1", claim, rule, "two or more constant speeds")
    parts, ev = [], []
    for key, f, unit in (("re_rms", 1e3, "mm"), ("uef_rms", 1.0, "N")):
        y = [v[key] for _, v in on]
        parts.append(bool(np.all(np.diff(y) > 0)))
        ev.append(f"{SHORT[key]} " + " → ".join(f"{f * x:.4g}" for x in y) + f" {unit}")
    return _row("3.1", claim, rule, parts, "; ".join(ev) + f" ({', '.join(n for n, _ in on)})")


def _peak_time(res, column="vehicle.ecc_fl"):
    rec = res["recording"]
    if column not in rec.columns or not len(rec):
        return None
    x = rec[column].abs()
    return float(x.idxmax())


def _phases(results, names, section, claim, worst, timing: bool):
    rule = (
        f"with EMC, RE and body acceleration RMS rise ≥ {MUCH:g} % in {worst}; {worst} has the largest "
        "rise of both among the phases"
        + (
            f"; the RE peak (front left, with UEF) lies in {RESONANCE[0]:g}–{RESONANCE[1]:g} s"
            if timing
            else ""
        )
        + "."
    )
    ch = _changes(results, names)
    if worst not in ch:
        return _missing(section, claim, rule, worst)
    w = ch[worst]
    parts = [w["re_rms"] >= MUCH and w["bva_rms"] >= MUCH]
    parts.append(all(w[k] >= max(c[k] for c in ch.values()) for k in ("re_rms", "bva_rms")))
    ev = "; ".join(f"{n}: {_pct(c, ['re_rms', 'bva_rms', 'uef_rms'])}" for n, c in ch.items())
    if timing:
        t = _peak_time(results[f"{worst}_Passive_emc_on"])
        parts.append(t is not None and RESONANCE[0] <= t <= RESONANCE[1])
        ev += f"; RE peak at {t:.2f} s" if t is not None else "; RE not recorded"
    return _row(section, claim, rule, parts, ev)


def _fishhook(results):
    claim = (
        "In the fishhook the UEF deteriorates body acceleration slightly; the other vertical metrics "
        "and the lateral stability (yaw rate, sideslip, RCF) are nearly unaffected."
    )
    rule = (
        f"body acceleration RMS rises (> 0 %); SD, TDL, roll, pitch |change| ≤ {LITTLE:g} %; yaw rate, "
        f"sideslip, RCF RMS |change| ≤ {LITTLE:g} %."
    )
    c, _, _ = _change(results, "fishhook_20")
    if not c:
        return _missing("3.4", claim, rule, "fishhook_20")
    vertical = ["sd_rms", "tdl_rms", "roll_rms", "pitch_rms"]
    lateral = [k for k in ("yaw_rate_rms", "sideslip_rms", "rcf_rms") if k in c]
    parts = [c["bva_rms"] > 0, all(abs(c[k]) <= LITTLE for k in vertical)]
    parts.append(bool(lateral) and all(abs(c[k]) <= LITTLE for k in lateral))
    names = {"yaw_rate_rms": "yaw rate", "sideslip_rms": "sideslip", "rcf_rms": "RCF"}
    ev = _pct(c, ["bva_rms", *vertical]) + "; " + ", ".join(f"{names[k]} {c[k]:+.1f} %" for k in lateral)
    return _row("3.4", claim, rule, parts, ev)


def _dmpc_beats(tables):
    claim = "DMPC reduces every metric against passive in both tables and beats PID on each."
    rule = "for each of the 6 metrics of Tables 1 and 2: DMPC ↓ > 0 and DMPC ↓ > PID ↓ (all: holds)."
    cells = [(name, r) for name, rows in tables for r in rows if r.get("DMPC_decrease_pct") is not None]
    if not cells:
        return _missing("5.3, 6", claim, rule, "the controllers")
    parts, ev = [], []
    for name, r in cells:
        d, p = r["DMPC_decrease_pct"], r.get("PID_decrease_pct")
        parts += [d > 0, p is not None and d > p]
        ev.append(
            f"{name} {SHORT[r['key']]} {d:.2f} vs {p:.2f} %"
            if p is not None
            else f"{name} {r['key']} {d:.1f} %"
        )
    n_red = sum(parts[0::2])
    n_beat = sum(parts[1::2])
    lead = f"reduces {n_red}/{len(cells)}, beats PID on {n_beat}/{len(cells)}: "
    return _row("5.3, 6", claim, rule, parts, lead + "; ".join(ev))


def _reaches(rows, scenario, table):
    goal = PAPER_MIN_REDUCTION[scenario]
    claim = (
        f"DMPC reaches the paper's reductions in {table} ("
        + ", ".join(f"{SHORT[k]} ≥ {v:g} %" for k, v in goal.items())
        + ")."
    )
    rule = "holds if every listed reduction is reached, partly if some, does not hold if none."
    by = {r["key"]: r for r in rows}
    got = {k: by[k].get("DMPC_decrease_pct") for k in goal if k in by}
    if not got or any(v is None for v in got.values()):
        return _missing("6", claim, rule, f"{scenario} with DMPC")
    parts = [got[k] >= goal[k] for k in goal]
    ev = ", ".join(
        f"{SHORT[k]} {got[k]:.1f} % ({'≥' if ok else '<'} {goal[k]:g})"
        for k, ok in zip(goal, parts, strict=True)
    )
    return _row("6", claim, rule, parts, ev)


def findings(results: dict[str, dict], t1: list[dict], t2: list[dict]) -> list[dict]:
    """Every checked claim: ``section``, ``claim``, ``rule``, ``verdict`` (holds, partly, does
    not hold; ``not run`` where the study has no runs for it) and ``evidence`` (the numbers)."""
    return [
        _constant(results),
        _tyre_load(results),
        _growth(results),
        _phases(
            results,
            ACCEL,
            "3.2",
            "In acceleration the EMC makes RE and body acceleration deteriorate sharply, worst at low speed "
            f"(0–5 m/s), around {RESONANCE[0]:g}–{RESONANCE[1]:g} s.",
            "accel_0_5",
            True,
        ),
        _phases(
            results,
            DECEL,
            "3.3",
            "In deceleration likewise: the EMC's deterioration is worst in the lowest-speed phase (5–0 m/s).",
            "decel_5_0",
            False,
        ),
        _fishhook(results),
        _dmpc_beats([("T2", t2), ("T1", t1)]),
        _reaches(t2, "const_20", "Table 2 (20 m/s)"),
        _reaches(t1, "accel_0_5", "Table 1 (0–5 m/s)"),
    ]


def markdown_findings(rows: list[dict]) -> str:
    """The findings as a markdown table, then each one's rule."""
    lines = ["| # | paper § | claim | verdict | numbers |", "|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        lines.append(f"| {i} | {r['section']} | {r['claim']} | **{r['verdict']}** | {r['evidence']} |")
    lines += [
        "",
        "Rules (a verdict is *holds* if every part of its rule holds, *partly* if some, "
        "*does not hold* if none):",
        "",
    ]
    lines += [f"{i}. {r['rule']}" for i, r in enumerate(rows, 1)]
    return "\n".join(lines)
