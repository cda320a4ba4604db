"""Plots of recordings, compare reports and sweeps (PNG, matplotlib's Agg backend, no display needed).

Figures are made with :func:`figure`, a :class:`matplotlib.figure.Figure` on its own Agg canvas:
pyplot is never used, so plotting from a notebook or a GUI application neither switches the
caller's backend nor leaves figures open in its pyplot state. Each ``*_figure`` function returns
the Figure (constrained layout: legends stand outside the axes, to the right, and nothing is
clipped); each ``plot_*`` saves it (:func:`save`) and returns the path.
"""

from __future__ import annotations

import atexit
import math
import os
import shutil
import sys
import tempfile
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.core.files import atomic_path
from orchestrator.study.metrics import CORNERS, METRICS

__all__ = [
    "figure",
    "save",
    "traces_figure",
    "plot_traces",
    "compare_traces_figure",
    "plot_compare_traces",
    "compare_metrics_figure",
    "plot_compare_metrics",
    "sweep_figure",
    "plot_sweep",
    "plot_convergence",
    "matplotlib_config_dir",
]


def _corners(pattern: str) -> tuple[tuple[str, str], ...]:
    return tuple((pattern.format(c=c), c.upper()) for c in CORNERS)


# A unit shown instead of the recording's SI one: {SI unit: (shown unit, factor from SI)}.
_MM = {"m": ("mm", 1e3)}
_DEG = {"rad": ("deg", 180.0 / math.pi)}
# One panel per group of like signals, in this order: (title, ((column, legend label), ...),
# unit conversion); a group whose columns have different units is split, one panel per unit;
# any other column gets a panel of its own.
_GROUPS = (
    ("longitudinal speed", (("vehicle.vx", "vx, vehicle"), ("vehicle.v_ref", "v_ref, reference")), {}),
    ("steering: front-wheel angle", (("vehicle.steer", "steer"),), _DEG),
    ("body vertical acceleration", (("vehicle.az", "az, at the CG"),), {}),
    ("body roll and pitch angle", (("vehicle.roll", "roll"), ("vehicle.pitch", "pitch")), {}),
    ("yaw rate", (("vehicle.yaw_rate", "yaw rate"),), {}),
    ("sideslip angle", (("vehicle.sideslip", "sideslip"),), {}),
    ("rollover critical factor", (("vehicle.rcf", "RCF"),), {}),
    ("suspension deflection", _corners("vehicle.susp_defl_{c}"), _MM),
    ("tyre dynamic load", _corners("vehicle.tire_load_{c}"), {}),
    ("relative eccentricity (stator − rotor)", _corners("vehicle.ecc_{c}"), _MM),
    ("UEF: unbalanced electromagnetic force", _corners("uef_{c}.force"), {}),
)
# compare_traces_figure's panels: (column, title, unit conversion)
_KEY_SIGNALS = (
    ("vehicle.az", "body vertical acceleration", {}),
    ("vehicle.roll", "body roll angle", {}),
    ("vehicle.pitch", "body pitch angle", {}),
    ("vehicle.susp_defl_fl", "suspension deflection, FL", _MM),
    ("vehicle.tire_load_fl", "tyre dynamic load, FL", {}),
    ("vehicle.ecc_fl", "relative eccentricity, FL", _MM),
)
# and, when a recording steers (a fishhook), the lateral ones
_LATERAL_SIGNALS = (
    ("vehicle.yaw_rate", "yaw rate", {}),
    ("vehicle.sideslip", "sideslip angle", {}),
    ("vehicle.rcf", "rollover critical factor", {}),
)
_STYLES = {"vehicle.v_ref": {"color": "k", "ls": "--", "lw": 1.0}}  # a reference: dashed over vx
_PRETTY_UNITS = {"m/s2": "m/s²", "1": "–"}
MAX_PANELS = 12
_WINDOW_GID = "rms_window"  # the gid of the RMS window's shading on every panel


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return folder.is_dir() and os.access(folder, os.W_OK | os.X_OK)


def matplotlib_config_dir() -> str | None:
    """Call before matplotlib is imported. When matplotlib's config or cache folder cannot be
    written (a read-only or missing home), matplotlib warns and makes a ``matplotlib-*`` folder
    in TMPDIR, which a process ending without its atexit handlers (a pool worker) leaves behind.
    Then ``MPLCONFIGDIR`` is set instead, for this process and its children: to
    ``<cache>/matplotlib`` (the project's cache, :func:`fmus.bundle.cache_root`) if that is
    writable, else to a temporary folder this process removes at exit. Returns what it set."""
    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules:  # set, or too late
        return None
    home = Path(os.path.expanduser("~"))  # "~" itself when there is no home
    if sys.platform.startswith(("linux", "freebsd")):  # matplotlib's config and cache folders
        defaults = [
            Path(os.environ.get("XDG_CONFIG_HOME") or home / ".config") / "matplotlib",
            Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "matplotlib",
        ]
    else:
        defaults = [home / ".matplotlib"]
    if all(d.is_absolute() and _writable(d) for d in defaults):
        return None
    try:
        from fmus.bundle import cache_root

        folder = cache_root() / "matplotlib"
    except (ImportError, OSError, RuntimeError):  # RuntimeError: no home folder
        folder = None
    if folder is None or not _writable(folder):
        folder = Path(tempfile.mkdtemp(prefix="iwm_matplotlib_"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ["MPLCONFIGDIR"] = str(folder)
    return str(folder)


def figure(**kwargs):
    """A new :class:`matplotlib.figure.Figure` (``kwargs`` as for it) drawn by an Agg canvas."""
    matplotlib_config_dir()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def save(fig, path: str | Path, **kwargs) -> Path:
    """``fig.savefig(path, **kwargs)``, whole or not at all (:func:`orchestrator.core.files.atomic_path`:
    a full disk leaves no truncated PNG). Raises ``OSError``."""
    path = Path(path)
    with atomic_path(path) as tmp:  # the format from the suffix, which the temporary path keeps
        fig.savefig(tmp, **kwargs)
    return path


def _unit_label(unit: str) -> str:
    """``[unit]`` as an axis shows it (``m/s²``, ``–`` for 1), empty for no unit."""
    return f"[{_PRETTY_UNITS.get(unit, unit)}]" if unit else ""


def _shown(unit: str, convert: Mapping) -> tuple[str, float]:
    """The unit a signal in SI ``unit`` is shown in, and the factor to it."""
    return convert.get(unit, (unit, 1.0))


def _legend_right(ax, **kwargs):
    """The axes' legend outside it, to the right of its top corner."""
    kwargs.setdefault("fontsize", 8)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, **kwargs)


def _shade_window(axes, window, t: np.ndarray) -> None:
    """Shade ``window`` (s), clipped to the times ``t``, on every one of ``axes``; the first one's
    shading is labelled "RMS window" (its legend's entry)."""
    if window is None or not len(t):
        return
    t0, t1 = max(float(window[0]), float(t.min())), min(float(window[1]), float(t.max()))
    if not t1 > t0:
        return
    for i, ax in enumerate(axes):
        label = "RMS window" if i == 0 else "_nolegend_"
        ax.axvspan(t0, t1, color="0.55", alpha=0.15, lw=0, label=label, gid=_WINDOW_GID, zorder=0)


def _finish_time_axes(fig, axes, t: np.ndarray, title: str) -> None:
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
        ax.ticklabel_format(axis="y", useOffset=False)  # 20.00 m/s, not 0.01 + 1.999e1
        if len(t) > 1:
            ax.set_xlim(float(t.min()), float(t.max()))
    axes[-1].set_xlabel("time [s]", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)


def _trace_panels(df: pd.DataFrame) -> list[tuple[str, list[tuple[str, str]], str, float]]:
    """The panels of :func:`traces_figure`: (title, [(column, legend label)], unit shown, factor)."""
    units = df.attrs.get("units", {})
    panels, used = [], set()
    for title, signals, convert in _GROUPS:
        by_unit: dict[str, list[tuple[str, str]]] = {}
        for c, label in signals:
            if c in df.columns:
                by_unit.setdefault(units.get(c, ""), []).append((c, label))
                used.add(c)
        for unit, present in by_unit.items():
            panels.append((title, present, *_shown(unit, convert)))
    for c in df.columns:
        if c not in used:
            panels.append((str(c), [(c, str(c).partition(".")[2] or str(c))], units.get(c, ""), 1.0))
    return panels[:MAX_PANELS]


def traces_figure(df: pd.DataFrame, *, title: str = "", window: Sequence[float] | None = None):
    """Every column of recording ``df`` (index: time in s; units in ``df.attrs["units"]``, SI)
    against time, like signals grouped into panels with titles in words, one unit per panel, on
    its y axis (eccentricity and suspension deflection in mm, steering in degrees, the rest in
    SI): speed (``vehicle.vx``, ``vehicle.v_ref``), steering (``vehicle.steer``), body
    acceleration, roll and pitch, yaw rate, sideslip, RCF, then the corners' signals (FL, FR, RL,
    RR); any other column in a panel of its own; at most :data:`MAX_PANELS` panels. Every panel
    has its legend, outside the axes. ``window``: ``(t0, t1)`` in s, the RMS window, shaded on
    every panel. ``title``: the figure's title. Returns the Figure."""
    panels = _trace_panels(df)
    t = df.index.to_numpy(dtype=float)
    fig = figure(figsize=(10, 1.7 * max(len(panels), 1) + 0.9), layout="constrained")
    axes = list(fig.subplots(max(len(panels), 1), 1, sharex=True, squeeze=False)[:, 0])
    _shade_window(axes, window, t)
    for ax, (name, signals, unit, k) in zip(axes, panels, strict=False):  # no columns: one empty panel
        for c, label in signals:
            style = {"lw": 0.8, **_STYLES.get(c, {})}
            ax.plot(t, k * df[c].to_numpy(dtype=float), label=label, **style)
        ax.set_ylabel(_unit_label(unit), fontsize=9)
        ax.set_title(name, fontsize=10, loc="left")
        _legend_right(ax)
    _finish_time_axes(fig, axes, t, title)
    return fig


def plot_traces(
    df: pd.DataFrame, path: str | Path, *, title: str = "", window: Sequence[float] | None = None
) -> Path:
    """Save :func:`traces_figure` ``(df, title=title, window=window)`` as ``path`` (PNG); returns it."""
    return save(traces_figure(df, title=title, window=window), path, dpi=110)


def compare_traces_figure(
    recordings: Mapping[str, pd.DataFrame], *, title: str = "", window: Sequence[float] | None = None
):
    """The key signals of several runs over one another: ``recordings`` maps each run's label to
    its recording (as for :func:`traces_figure`), in the order to draw them, each run one colour.
    One panel per key signal some recording has: body vertical acceleration [m/s²], roll and
    pitch [rad], suspension deflection FL [mm], tyre dynamic load FL [N], relative eccentricity
    FL [mm]. One legend for the runs, outside the axes; ``window`` ``(t0, t1)`` (s) shaded on every
    panel. Returns the Figure."""
    runs = list(recordings.items())
    steers = any("vehicle.steer" in df.columns and df["vehicle.steer"].abs().max() > 0 for _, df in runs)
    signals = _KEY_SIGNALS + (_LATERAL_SIGNALS if steers else ())
    keys = [s for s in signals if any(s[0] in df.columns for _, df in runs)]
    fig = figure(figsize=(10, 1.9 * max(len(keys), 1) + 0.9), layout="constrained")
    axes = list(fig.subplots(max(len(keys), 1), 1, sharex=True, squeeze=False)[:, 0])
    t = np.concatenate([df.index.to_numpy(dtype=float) for _, df in runs] or [np.zeros(0)])
    _shade_window(axes, window, t)
    for ax, (column, name, convert) in zip(axes, keys, strict=False):
        unit = ""
        for j, (label, df) in enumerate(runs):
            if column in df.columns:
                unit, k = _shown(df.attrs.get("units", {}).get(column, ""), convert)
                x = df.index.to_numpy(dtype=float)
                ax.plot(x, k * df[column].to_numpy(dtype=float), lw=0.8, color=f"C{j}", label=label)
        ax.set_ylabel(_unit_label(unit), fontsize=9)
        ax.set_title(name, fontsize=10, loc="left")
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:  # a run the first panel's signal lacks
        more = [(h, lab) for h, lab in zip(*ax.get_legend_handles_labels(), strict=True) if lab not in labels]
        handles += [h for h, _ in more]
        labels += [lab for _, lab in more]
    if handles:
        _legend_right(axes[0], handles=handles, labels=labels, fontsize=9, title="run")
    _finish_time_axes(fig, axes, t, title)
    return fig


def plot_compare_traces(
    recordings: Mapping[str, pd.DataFrame],
    path: str | Path,
    *,
    title: str = "",
    window: Sequence[float] | None = None,
) -> Path:
    """Save :func:`compare_traces_figure` as ``path`` (PNG); returns it."""
    return save(compare_traces_figure(recordings, title=title, window=window), path, dpi=110)


def _finite(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _metric_keys(keys) -> list[str]:
    """``keys`` once each, ``corners`` left out, :data:`METRICS`' order first, then the others."""
    keys = [k for k in dict.fromkeys(keys) if k != "corners"]
    order = list(METRICS)
    return sorted(keys, key=lambda k: order.index(k) if k in order else len(order))


def _metric_name(key: str) -> str:
    m = METRICS.get(key)
    return m.label if m is None or not key.endswith("_rms") else f"{m.label} RMS"


def _metric_unit(key: str, units: Mapping) -> tuple[str, float]:
    """The unit metric ``key`` is shown in (:data:`METRICS`' ``shown`` when ``units`` gives its SI
    unit, else the unit given) and the factor to it."""
    m, unit = METRICS.get(key), units.get(key, "")
    if m is not None and unit in ("", m.unit):
        return m.shown, m.scale
    return _PRETTY_UNITS.get(unit, unit), 1.0


def _run_label(run: Mapping, both_emc: bool) -> str:
    label = str(run.get("label") or run.get("variant") or "?")
    return f"{label}, EMC {'on' if run.get('emc', True) else 'off'}" if both_emc else label


def compare_metrics_figure(report: Mapping):
    """A bar chart of a compare report (:func:`orchestrator.study.compare.compare`'s): one group
    of bars per metric (:data:`METRICS`' labels), one bar per run (its ``label``, else its
    ``variant``; ``EMC on/off`` added when the report has both), its value written on it. With
    ``change_pct`` in the runs: the per-cent change against the baseline (whose own bars, all 0,
    are left out) on one axis, with a zero line; else the values, one small panel per metric,
    in the unit of the tables (``report["units"]`` gives the SI one). A run without metrics (one
    that failed) is named in the title. Returns the Figure."""
    runs = list(report.get("runs", []))
    base = report.get("baseline") or {}
    both = len({bool(r.get("emc", True)) for r in runs}) > 1

    def is_base(r):
        return bool(base) and (r.get("variant"), bool(r.get("emc", True))) == (
            base.get("variant"),
            bool(base.get("emc", True)),
        )

    base_run = next((r for r in runs if is_base(r)), base)
    pct = any(r.get("change_pct") for r in runs)
    field = "change_pct" if pct else "metrics"
    shown = [r for r in runs if r.get(field) and not (pct and is_base(r))]
    failed = [_run_label(r, both) for r in runs if not r.get("metrics")]
    keys = _metric_keys(k for r in shown for k in r[field] if _finite(r[field][k]))
    heading = f"{report.get('scenario') or 'compare'}: metrics over the RMS window"
    if failed:
        heading += f"\nno metrics (failed): {', '.join(failed)}"
    width = 0.8 / max(len(shown), 1)
    if pct:
        size = (min(14.0, max(7.0, 0.4 * len(keys) * max(len(shown), 2) + 3.5)), 5.0)
        fig = figure(figsize=size, layout="constrained")
        ax = fig.subplots()
        upright = (size[0] - 3.5) / max(len(keys), 1) * width < 0.3  # bar width in inches: "-12.3" fits?
        for j, r in enumerate(shown):
            xs = [i for i, k in enumerate(keys) if _finite(r[field].get(k))]
            offset = (j - (len(shown) - 1) / 2) * width
            heights = [r[field][keys[i]] for i in xs]
            bars = ax.bar([i + offset for i in xs], heights, width, color=f"C{j}", label=_run_label(r, both))
            ax.bar_label(bars, fmt="%+.1f", fontsize=8, padding=2, rotation=90 if upright else 0)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(
            range(len(keys)),
            [textwrap.fill(_metric_name(k), 13, break_long_words=False) for k in keys],
            fontsize=8,
        )
        base_name = _run_label(base_run, both) if base_run else "the baseline"
        ax.set_ylabel(f"change against {base_name} [%]", fontsize=9)
        ax.set_title(f"negative: lower than {base_name}", fontsize=9, loc="left")
        ax.margins(y=0.12)
        ax.grid(axis="y", alpha=0.3)
        if shown:
            _legend_right(ax, title="run", fontsize=9)
        fig.suptitle(heading, fontsize=11)
        return fig
    ncols = min(len(keys), 3) or 1
    nrows = max(math.ceil(len(keys) / ncols), 1)
    fig = figure(figsize=(3.6 * ncols + 0.5, 2.9 * nrows + 0.8), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    names = [textwrap.fill(_run_label(r, both), 12, break_long_words=False) for r in shown]
    for ax, key in zip(axes, keys, strict=False):
        unit, k = _metric_unit(key, report.get("units", {}))
        for j, r in enumerate(shown):
            value = r[field].get(key)
            if _finite(value):
                bars = ax.bar([j], [k * value], 0.7, color=f"C{j}")
                ax.bar_label(bars, fmt="%.3g", fontsize=8, padding=2)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(range(len(shown)), names, fontsize=8)
        ax.set_ylabel(_unit_label(unit), fontsize=9)
        ax.set_title(_metric_name(key), fontsize=9, loc="left")
        ax.margins(y=0.15)
        ax.grid(axis="y", alpha=0.3)
    for ax in axes[len(keys) :]:
        ax.set_visible(False)
    fig.suptitle(heading, fontsize=11)
    return fig


def plot_compare_metrics(report: Mapping, path: str | Path) -> Path:
    """Save :func:`compare_metrics_figure` ``(report)`` as ``path`` (PNG); returns it."""
    return save(compare_metrics_figure(report), path, dpi=110)


def _value_text(value) -> str:
    return f"{value:g}" if _finite(value) else str(value)


def _number(value) -> float | None:
    try:
        return float(value) if not isinstance(value, bool) else None
    except (TypeError, ValueError):
        return None


def _emc_on(value) -> bool:
    return value if isinstance(value, bool) else str(value).strip().lower() in ("true", "1", "on")


def sweep_figure(
    rows: Sequence[Mapping], params: Sequence[str], units: Mapping[str, str], *, design: bool = False
):
    """A sweep's results: one panel per metric (the keys of ``units``, its SI unit each, as in
    :data:`METRICS`; shown in the unit of the tables) against the first of the swept ``params``
    (log x when its values are positive and span more than 30×). ``rows``: one dict per run,
    ``params``' values, ``status`` and the metrics; ``emc`` and ``scenario`` too, optionally. One
    line per value of the second parameter (legend titled with its name), further parameters
    and, when the rows have more than one, the EMC setting and scenario in the lines' labels.
    Rows whose status is not ``ok`` (and missing values) are left out, and counted in the title.
    ``design``: the rows are a list of points (``[[points]]``), not a product: each metric is
    drawn against the first parameter as points, not lines, one series per EMC setting and
    scenario only. Returns the Figure."""
    params = list(params)
    swept = params[:1] if design else params  # a design's other values are not series
    ok = [r for r in rows if r.get("status") == "ok"]
    keys = _metric_keys(k for k in units if any(_finite(r.get(k)) for r in ok))
    axes_keys = [a for a in ("emc", "scenario") if len({str(r.get(a)) for r in rows}) > 1]
    series: dict[tuple, list[Mapping]] = {}
    for r in ok:
        series.setdefault(tuple(str(r.get(p)) for p in (*swept[1:], *axes_keys)), []).append(r)

    def label(r: Mapping) -> str:
        parts = [_value_text(r.get(swept[1]))] if len(swept) > 1 else []
        parts += [f"{p} = {_value_text(r.get(p))}" for p in swept[2:]]
        if "emc" in axes_keys:
            parts.append(f"EMC {'on' if _emc_on(r.get('emc')) else 'off'}")
        if "scenario" in axes_keys:
            parts.append(str(r.get("scenario") or "default scenario"))
        return ", ".join(parts)

    x_all = [_number(r.get(params[0])) for r in ok] if params else []
    numeric = bool(x_all) and all(x is not None for x in x_all)
    ncols = min(len(keys), 3) or 1
    nrows = max(math.ceil(len(keys) / ncols), 1)
    fig = figure(figsize=(4.0 * ncols + 1.5, 3.0 * nrows + 0.8), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, key in zip(axes, keys, strict=False):
        unit, k = _metric_unit(key, units)
        for j, group in enumerate(series.values()):
            points = [(r.get(params[0]), k * r[key]) for r in group if _finite(r.get(key))]
            if numeric:
                points = sorted((float(x), y) for x, y in points)
            if points:
                xs, ys = zip(*points, strict=True)
                # lines over one another told apart: markers, dashes, every other one hollow
                style = dict(marker="osD^v"[j % 5], ls=("-", "--", "-.", ":")[j % 4], ms=6 if j % 2 else 4.5)
                style["mfc"] = "none" if j % 2 else f"C{j % 10}"
                if design:
                    style["ls"] = "none"
                ax.plot(xs, ys, lw=1.2, color=f"C{j % 10}", label=label(group[0]) or None, **style)
        ax.set_ylabel(f"{_metric_name(key)} {_unit_label(unit)}", fontsize=9)
        ax.set_xlabel(params[0] if params else "", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=8)
        if numeric and min(x_all) > 0 and max(x_all) > 30 * min(x_all):
            ax.set_xscale("log")
    for ax in axes[len(keys) :]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        _legend_right(
            axes[ncols - 1], handles=handles, labels=labels, title=swept[1] if len(swept) > 1 else None
        )
    heading = f"sweep over {', '.join(params)}" if params else "sweep"
    if design and len(params) > 1:
        heading += f" ({len(rows)} points of a design, against {params[0]})"
    n_bad = len(rows) - len(ok)
    if n_bad:
        heading += f"\n{n_bad} of {len(rows)} runs failed or did not finish (left out)"
    fig.suptitle(heading, fontsize=11)
    return fig


def plot_sweep(
    rows: Sequence[Mapping],
    params: Sequence[str],
    units: Mapping[str, str],
    path: str | Path,
    *,
    design: bool = False,
) -> Path:
    """Save :func:`sweep_figure` ``(rows, params, units, design=)`` as ``path`` (PNG); returns it."""
    return save(sweep_figure(rows, params, units, design=design), path, dpi=110)


def plot_convergence(study: dict, path: str | Path) -> Path:
    """RE RMS against macro step for each algorithm and coupling, with the monolithic reference,
    and every metric's worst relative error against the step (log-log): the convergence study's
    figure."""
    fig = figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    ref = study["reference"].get("re_rms")
    algorithms = list(dict.fromkeys(r.get("algorithm", "") for r in study["runs"]))
    for j, algorithm in enumerate(algorithms):
        for coupling, marker, ls in (("jacobian", "o", "-"), ("zoh", "s", "--")):
            runs = sorted(
                (
                    r
                    for r in study["runs"]
                    if (r["coupling"], r.get("algorithm", "")) == (coupling, algorithm)
                ),
                key=lambda r: r["step"],
            )
            if not runs:
                continue
            h = [1e3 * r["step"] for r in runs]
            style = dict(marker=marker, ls=ls, color=f"C{j}", label=f"{algorithm} {coupling}".strip())
            ax1.plot(h, [1e3 * r["metrics"]["re_rms"] for r in runs], **style)
            ax2.loglog(h, [max(r["max_abs_rel_err"], 1e-6) * 100 for r in runs], **style)
    if ref is not None:
        ax1.axhline(1e3 * ref, color="k", lw=0.8, ls="--", label="monolithic reference")
    ax1.set_xlabel("macro step H [ms]")
    ax1.set_ylabel("relative eccentricity RMS [mm]")
    ax1.set_title("RE RMS against macro step", fontsize=9, loc="left")
    ax2.axhline(1.0, color="r", lw=0.8, ls=":", label="1 %: what the tests hold every metric to")
    ax2.set_xlabel("macro step H [ms]")
    ax2.set_ylabel("worst |relative error| over the metrics [%]")
    ax2.set_title("co-simulation error against the reference", fontsize=9, loc="left")
    steps = sorted({1e3 * r["step"] for r in study["runs"]})
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        ax.set_xticks(steps, [f"{h:g}" for h in steps])
        ax.minorticks_off()
    fig.suptitle(
        f"{study.get('controller', study.get('variant', ''))} / {study.get('scenario') or ''}", fontsize=10
    )
    fig.tight_layout()
    return save(fig, path, dpi=110)
