"""The motor's UEF characteristic: force against eccentricity at 0, 30 and 100 A (table and plot).

How the current is applied: as a q-axis current i_q (i_d = 0), the phase currents from the inverse
amplitude-invariant Park transform at each rotor position; every value is the mean over theta_e
uniformly in [0, 2π) (all rotor-position dependence has period 2π in theta_e, so this is the
mean over a rotor revolution), with the extremes over the revolution beside it. The rotating
2·f_e force of the tooth-coil winding (≈ 1.9 N/A) makes the spread under current.

``python -m orchestrator.study.characteristic [OUT_DIR]`` (default results/uef).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from fmus.models.motor import MotorGeometry
from fmus.models.uef import cached_model, uef_characteristic
from orchestrator.core.observer import write_csv

__all__ = ["run", "ECCENTRICITY", "CURRENTS"]

ECCENTRICITY = np.linspace(0.0, 0.8e-3, 9)  # m, up to the air gap δ0
CURRENTS = (0.0, 30.0, 100.0)  # A, q-axis
UNITS = {
    "ecc": "m",
    "i_q": "A",
    "force_mean": "N",
    "force_min": "N",
    "force_max": "N",
    "stiffness_mean": "N/m",
}


def run(out_dir: Path) -> pd.DataFrame:
    """Print the UEF table, save ``out_dir/uef_characteristic.png`` and ``.csv`` (units in
    ``uef_characteristic.units.json``) and return the table.

    One row per (i_q, ecc): ecc (m), i_q (A), force_mean/min/max (N) over a revolution and
    stiffness_mean (N/m); units in ``df.attrs['units']``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = cached_model(MotorGeometry())
    table = uef_characteristic(ECCENTRICITY, CURRENTS, model=model)
    rows = []
    for i, current in enumerate(table.current):
        for j, ecc in enumerate(table.ecc):
            rows.append(
                dict(
                    ecc=ecc,
                    i_q=current,
                    force_mean=table.force_mean[i, j],
                    force_min=table.force_min[i, j],
                    force_max=table.force_max[i, j],
                    stiffness_mean=table.stiffness_mean[i, j],
                )
            )
    df = pd.DataFrame(rows)
    df.attrs["units"] = dict(UNITS)
    k0 = float(table.stiffness_mean[list(table.current).index(0.0), 0]) if 0.0 in table.current else None

    print(
        "Unbalanced electromagnetic force of one motor (Table A1), i_q applied; "
        "mean [min, max] over a revolution"
    )
    print(table.format())
    if k0 is not None:
        print(f"  linear stiffness at zero eccentricity and current: {k0 / 1e6:.3f} MN/m")
    _plot(df, k0, out_dir / "uef_characteristic.png")
    indexed = df.set_index(["i_q", "ecc"])
    indexed.attrs["units"] = dict(UNITS)
    write_csv(indexed, out_dir / "uef_characteristic.csv")
    return df


def _plot(df: pd.DataFrame, k0: float | None, path: Path) -> Path:
    from orchestrator.study.plots import figure, save

    fig = figure(figsize=(7.0, 4.6), dpi=120)  # first: it chooses matplotlib's config folder
    import matplotlib

    ax = fig.subplots()
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, (current, part) in enumerate(df.groupby("i_q", sort=True)):
        e_mm = part["ecc"].to_numpy() * 1e3
        c = colours[n % len(colours)]
        ax.plot(e_mm, part["force_mean"], "o-", color=c, label=f"i_q = {current:g} A (mean)")
        ax.fill_between(e_mm, part["force_min"], part["force_max"], color=c, alpha=0.15, lw=0)
    if k0 is not None:
        e = np.linspace(0.0, df["ecc"].max(), 50)
        ax.plot(e * 1e3, k0 * e, "k--", lw=1, label=f"linear stiffness at e = 0, 0 A: {k0 / 1e6:.2f} MN/m")
    ax.set_xlabel("eccentricity e (mm)")
    ax.set_ylabel("vertical UEF on the stator (N)")
    ax.set_title("UEF against static eccentricity (band: min–max over a revolution)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left")
    fig.tight_layout()
    return save(fig, path)  # whole or not at all


if __name__ == "__main__":
    run(Path(sys.argv[1] if len(sys.argv) > 1 else "results/uef"))
