"""The paper study's figures: the paper's Figs. 4, 6–7 (passive with and without UEF) and 15–16
(passive, PID and DMPC), as PNGs of stacked time traces with units."""

from __future__ import annotations

from pathlib import Path

from .report import CONTROLLERS

__all__ = ["figure_emc", "figure_controllers"]


def figure_emc(results: dict, scenario: str, path: Path, title: str) -> Path | None:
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


def figure_controllers(results: dict, scenario: str, path: Path, title: str) -> Path | None:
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
