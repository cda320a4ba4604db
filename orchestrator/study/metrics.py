"""The reported metrics (docs/design.md's keys, SI units) from a recording, and per-cent changes.

Definitions (``x`` over the analysis window ``[t0, t1]``, both ends included, the samples of
the recording, i.e. one per recording interval; RMS = sqrt(mean(x²)), about zero, which is
static equilibrium for every vertical signal; nothing is detrended):

- ``bva_rms`` (m/s²): RMS of ``vehicle.az``, body vertical acceleration at the centre of gravity;
- ``roll_rms``, ``pitch_rms`` (rad): RMS of ``vehicle.roll``, ``vehicle.pitch``;
- ``sd_rms`` (m), ``tdl_rms`` (N), ``re_rms`` (m): the four corners pooled, sqrt of the mean of
  the corners' mean squares (= the RMS of all four corners' samples together) of
  ``vehicle.susp_defl_<c>``, ``vehicle.tire_load_<c>`` (dynamic part) and ``vehicle.ecc_<c>``
  (relative eccentricity); each corner's own RMS under ``corners[<c>]``;
- fishhook only: ``yaw_rate_rms`` (rad/s), ``sideslip_rms`` (rad), and ``rcf_max``, the largest
  ``|vehicle.rcf|`` (rollover critical factor) in the window.

The window is the scenario's (:meth:`fmus.models.scenario.Scenario.analysis_window`) clipped to
the recording (:func:`analysis_window`). A run shorter than the scenario gets the part of the
window it covers, with a note saying so; a run that ends before the window opens gets no metrics
(the start-up transient is never passed off as the scenario's RMS), with a note. A system without a
scenario uses the whole recording.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from fmus.models.corners import CORNERS
from orchestrator.core.observer import analysis_window

if TYPE_CHECKING:  # pandas costs 0.4 s to import: only where a DataFrame is made or read
    import pandas as pd

__all__ = [
    "CORNERS",
    "Metric",
    "METRICS",
    "EXTRA",
    "METRIC_KEYS",
    "default_signals",
    "METRIC_UNITS",
    "compute_metrics",
    "percent_change",
    "analysis_window",
    "rms",
    "signal_rms",
]

VEHICLE = "vehicle"
_BODY = {"bva_rms": "az", "roll_rms": "roll", "pitch_rms": "pitch"}
_CORNER = {"sd_rms": "susp_defl_{c}", "tdl_rms": "tire_load_{c}", "re_rms": "ecc_{c}"}
_FISHHOOK = {"yaw_rate_rms": "yaw_rate", "sideslip_rms": "sideslip"}


@dataclass(frozen=True)
class Metric:
    """How a metric is named and shown: ``label`` in tables, ``short`` in the findings' evidence,
    ``unit`` its SI unit as the FMUs write units, ``shown``/``scale`` the unit the tables and
    figures show it in (the paper's) and the factor from SI to it."""

    key: str
    label: str
    short: str
    unit: str
    shown: str
    scale: float = 1.0


# every metric the runs give, the paper's six first, then the fishhook's lateral ones
METRICS = {
    m.key: m
    for m in (
        Metric("bva_rms", "Body acceleration", "BVA", "m/s2", "m/s²"),
        Metric("sd_rms", "Suspension deflection", "SD", "m", "cm", 100.0),
        Metric("tdl_rms", "Tyre dynamic load", "TDL", "N", "N"),
        Metric("roll_rms", "Body roll angle", "roll", "rad", "rad"),
        Metric("pitch_rms", "Body pitch angle", "pitch", "rad", "rad"),
        Metric("re_rms", "Relative eccentricity", "RE", "m", "mm", 1000.0),
        Metric("yaw_rate_rms", "Yaw rate", "yaw rate", "rad/s", "rad/s"),
        Metric("sideslip_rms", "Sideslip angle", "sideslip", "rad", "rad"),
        Metric("rcf_max", "Rollover critical factor, max", "RCF max", "1", "–"),
    )
}
# what the paper's study tabulates beside them (not metrics of a run: computed from its recording)
EXTRA = {
    m.key: m
    for m in (
        Metric("uef_rms", "UEF, front left", "UEF", "N", "N"),
        Metric("rcf_rms", "Rollover critical factor", "RCF", "1", "–"),
    )
}
METRIC_KEYS = tuple(METRICS)[:6]
METRIC_UNITS = {k: m.unit for k, m in METRICS.items()}  # SI unit of every metric key


def metric_signals() -> list[str]:
    """Every vehicle signal a metric uses."""
    names = list(_BODY.values()) + list(_FISHHOOK.values()) + ["rcf"]
    names += [p.format(c=c) for p in _CORNER.values() for c in CORNERS]
    return [f"{VEHICLE}.{n}" for n in names]


def default_signals(execution) -> list[str]:
    """The default recording: the metric signals, ``uef_<c>.force``, and the speed and
    front-wheel steer the traces plot (what a scenario drives), those the system has."""
    wanted = metric_signals() + [f"uef_{c}.force" for c in CORNERS]
    wanted += [f"{VEHICLE}.{n}" for n in ("vx", "steer")]
    out = []
    for sig in wanted:
        comp, _, name = sig.partition(".")
        fmu = execution.fmus.get(comp)
        if fmu is not None and name in fmu.variables:
            out.append(sig)
    return out


def rms(x) -> float:
    """Root mean square of the samples ``x`` about zero (NaN for none)."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def signal_rms(df: pd.DataFrame, column: str, window: tuple[float, float] | None = None) -> float:
    """:func:`rms` of one recorded signal over ``window`` (s, both ends included; default all)."""
    x = df[column]
    if window is not None:
        x = x[(x.index >= window[0]) & (x.index <= window[1])]
    return rms(x.to_numpy())


def compute_metrics(
    df: pd.DataFrame, window: tuple[float, float] | None = None, *, fishhook: bool = False
) -> dict:
    """The metrics of recording ``df`` over ``window`` (s, both ends included; default the whole
    recording; see the module docstring); keys whose signals were not recorded are left out."""
    if window is not None and len(df.index):
        sel = df[(df.index >= window[0]) & (df.index <= window[1])]
    else:
        sel = df

    def col(name: str) -> np.ndarray | None:
        key = f"{VEHICLE}.{name}"
        return sel[key].to_numpy() if key in sel.columns else None

    out: dict = {}
    for key, name in _BODY.items():
        x = col(name)
        if x is not None:
            out[key] = rms(x)
    corners: dict[str, dict[str, float]] = {}
    for key, pattern in _CORNER.items():
        per = {c: col(pattern.format(c=c)) for c in CORNERS}
        per = {c: x for c, x in per.items() if x is not None}
        if per:
            for c, x in per.items():
                corners.setdefault(c, {})[key] = rms(x)
            out[key] = float(np.sqrt(np.mean([rms(x) ** 2 for x in per.values()])))
    if fishhook:
        for key, name in _FISHHOOK.items():
            x = col(name)
            if x is not None:
                out[key] = rms(x)
        x = col("rcf")
        if x is not None:
            out["rcf_max"] = float(np.max(np.abs(x))) if len(x) else math.nan
    ordered = {k: out[k] for k in (*METRIC_KEYS, "yaw_rate_rms", "sideslip_rms", "rcf_max") if k in out}
    if corners:
        ordered["corners"] = corners
    return ordered


def percent_change(metrics: dict, baseline: dict) -> dict:
    """``100·(m − b)/b`` for every metric (and corner) present in both; ``None`` where b = 0."""
    out: dict = {}
    for key, value in metrics.items():
        if key not in baseline:
            continue
        if isinstance(value, dict):
            out[key] = percent_change(value, baseline[key])
        else:
            b = baseline[key]
            out[key] = None if not b or not math.isfinite(b) else 100.0 * (value - b) / b
    return out
