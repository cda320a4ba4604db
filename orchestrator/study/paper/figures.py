"""The paper study's figures, as PNGs with units on every axis: the paper's Figs. 4, 6–7, 11–12
(passive with and without UEF), 10 (the fishhook's steer), 5, 8, 9 (RMS against speed or phase,
with and without UEF) and 15–16 (passive, PID and DMPC).

*With UEF* is EMC on (the motor's unbalanced electromagnetic force acts on the wheel), *without
UEF* EMC off (it is fed back as zero). Curves that coincide stay distinguishable: each series has
its own colour, line style and, in the RMS figures, marker; each panel's title gives every
series' RMS over the metrics' window; the with/without UEF figures add a column of the
difference.
"""

from __future__ import annotations

from pathlib import Path

from orchestrator.study.metrics import METRIC_KEYS, signal_rms
from orchestrator.study.paper.tables import CONTROLLERS, DISPLAY, UEF_DISPLAY, run_values

__all__ = [
    "EMC_LABELS",
    "PANELS",
    "figure_emc",
    "figure_controllers",
    "figure_rms",
    "figure_steer",
]

EMC_LABELS = (("on", "with UEF"), ("off", "without UEF"))
# signal -> (panel name, unit shown, factor from SI to it)
PANELS = {
    "vehicle.ecc_fl": ("relative eccentricity", "mm", 1e3),
    "uef_fl.force": ("UEF", "N", 1.0),
    "vehicle.az": ("body vertical acceleration", "m/s²", 1.0),
    "vehicle.susp_defl_fl": ("suspension deflection", "cm", 100.0),
    "vehicle.tire_load_fl": ("tyre dynamic load", "N", 1.0),
    "vehicle.roll": ("body roll angle", "rad", 1.0),
    "vehicle.pitch": ("body pitch angle", "rad", 1.0),
    "vehicle.yaw_rate": ("yaw rate", "rad/s", 1.0),
    "vehicle.sideslip": ("sideslip angle", "rad", 1.0),
    "vehicle.rcf": ("rollover critical factor", "–", 1.0),
}
VERTICAL = (
    "vehicle.ecc_fl",
    "uef_fl.force",
    "vehicle.az",
    "vehicle.susp_defl_fl",
    "vehicle.tire_load_fl",
    "vehicle.roll",
    "vehicle.pitch",
)
# (colour, line style, marker) of the first, second, third series
STYLES = (("C0", "-", "o"), ("C3", "--", "s"), ("C2", ":", "^"))


def figure_emc(results: dict, scenario: str, path: Path, title: str, signals=VERTICAL) -> Path | None:
    """Paper Figs. 4, 6–7, 11–12: passive with and without UEF, ``signals`` (front left)."""
    runs = [(label, results.get(f"{scenario}_Passive_emc_{s}")) for s, label in EMC_LABELS]
    if not all(r and r["status"] == "ok" for _, r in runs):
        return None
    series = [(label, r["recording"], r.get("window")) for label, r in runs]
    return _panels(path, title, signals, series, diff=True)


def figure_controllers(results: dict, scenario: str, path: Path, title: str) -> Path | None:
    """Paper Figs. 15–16: passive, PID and DMPC, EMC on."""
    runs = [(label, results.get(f"{scenario}_{v}_emc_on")) for v, label in CONTROLLERS]
    runs = [(label, r["recording"], r.get("window")) for label, r in runs if r and r["status"] == "ok"]
    if len(runs) < 2:
        return None
    signals = [s for s in VERTICAL if s != "uef_fl.force"]
    return _panels(path, title, signals[1:] + signals[:1], runs)


def figure_steer(scenario, path: Path, title: str, recording=None) -> Path:
    """Paper Fig. 10: the scenario's front-wheel steer angle (rad and degrees) against time
    (``recording``'s times, else 1 ms over the scenario's duration)."""
    import numpy as np

    from orchestrator.study.plots import figure, save

    t = np.asarray(recording.index) if recording is not None else np.arange(0, scenario.duration, 1e-3)
    fig = figure(figsize=(9, 2.6))
    ax = fig.subplots()
    ax.plot(t, scenario.steer(t), color="C0", lw=1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("front-wheel angle [rad]")
    ax.grid(alpha=0.3)
    ax.secondary_yaxis("right", functions=(np.degrees, np.radians)).set_ylabel("[°]")
    ax.set_title(title, fontsize=10, loc="left")
    fig.tight_layout()
    save(fig, path, dpi=110)  # whole or not at all
    return path


def figure_rms(results: dict, names: list[str], labels: list[str], xlabel: str, path: Path, title: str):
    """Paper Figs. 5, 8, 9: the six metrics' RMS and the UEF's (front left) in the scenarios
    ``names`` (x labels ``labels``), with and without UEF, and the change with UEF (%)."""
    from orchestrator.study.plots import figure, save

    cols = [
        (
            n,
            lab,
            run_values(results.get(f"{n}_Passive_emc_on")),
            run_values(results.get(f"{n}_Passive_emc_off")),
        )
        for n, lab in zip(names, labels, strict=True)
    ]
    cols = [c for c in cols if c[2] and c[3]]
    if not cols:
        return None
    x = list(range(len(cols)))
    keys = list(METRIC_KEYS) + ["uef_rms"]
    display = {**DISPLAY, **UEF_DISPLAY}
    fig = figure(figsize=(13, 6.4))
    axes = fig.subplots(2, 4).ravel()
    for ax, key in zip(axes, keys, strict=False):
        name, unit, factor = display[key]
        for (side, label), (color, ls, marker) in zip(EMC_LABELS, STYLES, strict=False):
            i = 2 if side == "on" else 3
            y = [c[i].get(key, float("nan")) * factor for c in cols]
            ax.plot(
                x, y, color=color, ls=ls, marker=marker, ms=6 if side == "on" else 8, mfc="none", label=label
            )
        ax.set_title(f"{name} RMS", fontsize=9, loc="left")
        ax.set_ylabel(f"[{unit}]")
    ax = axes[-1]
    for k, key in enumerate(keys):
        change = [100 * (c[2][key] - c[3][key]) / c[3][key] if c[3].get(key) else float("nan") for c in cols]
        ax.plot(x, change, marker="os^vDx*"[k % 7], ls="-", lw=0.9, label=display[key][0])
    ax.axhline(0, color="k", lw=0.6)
    ax.set_title("change with UEF (EMC on vs off)", fontsize=9, loc="left")
    ax.set_ylabel("[%]")
    ax.legend(fontsize=6.5, loc="best")
    for ax in axes:
        ax.set_xticks(x, [c[1] for c in cols], fontsize=8)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save(fig, path, dpi=110)  # whole or not at all
    return path


def _panels(path: Path, title: str, signals, series, diff: bool = False) -> Path:
    """Stacked traces of ``signals`` for each ``(label, recording, window)`` of ``series``;
    ``diff``: a right-hand column with the first series minus the second (same unit), so that
    a change hidden where the curves coincide shows."""
    from orchestrator.study.plots import figure, save

    diff = diff and len(series) == 2
    fig = figure(figsize=(13 if diff else 9, 1.7 * len(signals) + 0.7))
    axes = fig.subplots(
        len(signals), 2 if diff else 1, sharex=True, squeeze=False, width_ratios=[2.6, 1] if diff else None
    )
    window = series[0][2]
    t0 = series[0][1].index[0]
    shaded = window is not None and window[0] > t0
    for row, col in zip(axes, signals, strict=True):
        ax = row[0]
        name, unit, factor = PANELS[col]
        for a in row:
            if shaded:
                a.axvspan(t0, window[0], color="0.92", lw=0)
            a.grid(alpha=0.3)
        notes = []
        for (label, df, win), (color, ls, _m) in zip(series, STYLES, strict=False):
            if col in df.columns:
                lw = 0.8 if ls == "-" else 1.1
                ax.plot(df.index, df[col] * factor, color=color, ls=ls, lw=lw, label=label)
                notes.append(f"{label} {signal_rms(df, col, win) * factor:.4g}")
        ax.set_ylabel(f"[{unit}]")
        where = " (front left)" if col.endswith("_fl") or col.startswith("uef_fl") else ""
        ax.set_title(f"{name}{where}    RMS: {', '.join(notes)} {unit}", fontsize=8.5, loc="left")
        if diff:
            (la, a, _), (lb, b, _) = series
            if col in a.columns and col in b.columns:
                d = (a[col] - b[col].reindex(a.index)) * factor
                row[1].plot(d.index, d, color="k", lw=0.7)
            row[1].set_ylabel(f"[{unit}]")
            row[1].set_title(f"{la} − {lb}", fontsize=8.5, loc="left")
    axes[0, 0].legend(fontsize=8, ncol=len(series), loc="upper right")
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    fig.suptitle(title + ("  (grey: before the RMS window)" if shaded else ""), fontsize=10)
    fig.tight_layout()
    save(fig, path, dpi=110)  # whole or not at all
    return path
