"""Time-trace plots of a recording (PNG, matplotlib's Agg backend, no display needed).

Figures are made with :func:`figure`, a :class:`matplotlib.figure.Figure` on its own Agg canvas:
pyplot is never used, so plotting from a notebook or a GUI application neither switches the
caller's backend nor leaves figures open in its pyplot state.
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pandas as pd

from orchestrator.core.files import atomic_path

__all__ = ["figure", "save", "plot_traces", "plot_convergence", "matplotlib_config_dir"]

# One panel per group of like signals, in this order; anything else gets its own panels.
_GROUPS = (
    ("body vertical acceleration", ("vehicle.az",)),
    ("roll and pitch", ("vehicle.roll", "vehicle.pitch")),
    ("yaw rate and sideslip", ("vehicle.yaw_rate", "vehicle.sideslip")),
    ("rollover critical factor", ("vehicle.rcf",)),
    ("suspension deflection", tuple(f"vehicle.susp_defl_{c}" for c in ("fl", "fr", "rl", "rr"))),
    ("tyre dynamic load", tuple(f"vehicle.tire_load_{c}" for c in ("fl", "fr", "rl", "rr"))),
    ("relative eccentricity", tuple(f"vehicle.ecc_{c}" for c in ("fl", "fr", "rl", "rr"))),
    ("UEF", tuple(f"uef_{c}.force" for c in ("fl", "fr", "rl", "rr"))),
)
MAX_PANELS = 12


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


def plot_traces(df: pd.DataFrame, path: str | Path, *, title: str = "") -> Path:
    """Plot every column of ``df`` against time, grouped into panels, with units on the axes."""
    units = df.attrs.get("units", {})
    panels, used = [], set()
    for name, cols in _GROUPS:
        present = [c for c in cols if c in df.columns]
        if present:
            panels.append((name, present))
            used.update(present)
    for c in df.columns:
        if c not in used:
            panels.append((c, [c]))
    panels = panels[:MAX_PANELS]
    fig = figure(figsize=(9, 1.9 * len(panels) + 0.6))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)
    for ax, (name, cols) in zip(axes[:, 0], panels, strict=True):
        for c in cols:
            ax.plot(df.index, df[c], lw=0.8, label=c)
        unit = units.get(cols[0], "")
        ax.set_ylabel(f"[{unit}]" if unit else "")
        ax.set_title(name, fontsize=9, loc="left")
        if len(cols) > 1:
            ax.legend(fontsize=7, ncol=4, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save(fig, path, dpi=110)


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
    ax2.axhline(1.0, color="r", lw=0.8, ls=":", label="1 % target")
    ax2.set_xlabel("macro step H [ms]")
    ax2.set_ylabel("worst |relative error| over the metrics [%]")
    ax2.set_title("co-simulation error against the reference", fontsize=9, loc="left")
    steps = sorted({1e3 * r["step"] for r in study["runs"]})
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        ax.set_xticks(steps, [f"{h:g}" for h in steps])
        ax.minorticks_off()
    fig.suptitle(f"{study.get('variant', '')} / {study.get('scenario') or ''}", fontsize=10)
    fig.tight_layout()
    return save(fig, path, dpi=110)
