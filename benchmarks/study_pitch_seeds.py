"""Why the DMPC's pitch reduction at 20 m/s depends on the road seed: the pitch RMS split by
frequency band, passive against the DMPC, on road seeds 1, 2, 3.

``python -m benchmarks.study_pitch_seeds [SSP] [--out DIR]``

Six co-simulations (``Passive`` and ``SystemStructure``, const_20, EMC on, ``vehicle.road_seed``
1–3, each in its own process), ``vehicle.pitch`` over the scenario's RMS window (1–10 s). The
band RMS comes from the discrete Fourier transform of the window (Parseval: the bands' mean
squares add up to the total, about zero as the metric is). Writes ``pitch_seeds.md``,
``pitch_seeds.json`` and ``pitch_seeds.png`` (band RMS per band, passive and DMPC, per seed).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["BANDS", "SPLIT_HZ", "band_rms", "main"]

SEEDS = (1, 2, 3)
#: band edges of the figure (Hz)
BANDS = (0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.1, 2.5, 3.0, 5.0, 10.0, 500.0)
SPLIT_HZ = 1.2  # below: the band the controller takes pitch out of; above: where it adds some


def band_rms(x: np.ndarray, dt: float, edges) -> np.ndarray:
    """RMS of ``x`` (sampled every ``dt`` s, about zero) in each band ``[edges[i], edges[i+1])`` Hz,
    from its DFT; the squares add up to ``mean(x**2)`` when the bands cover 0 … Nyquist."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    power = np.abs(np.fft.rfft(x)) ** 2 / n**2
    power[1 : (n + 1) // 2] *= 2.0  # the negative frequencies (not DC, not Nyquist)
    f = np.fft.rfftfreq(n, dt)
    out = []
    for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        last = i == len(edges) - 2  # the last band includes its upper edge (Nyquist)
        out.append(power[(f >= lo) & ((f <= hi) if last else (f < hi))].sum())
    return np.sqrt(out)


def _pitch(ssp, variant: str, seed: int) -> tuple[np.ndarray, float]:
    from orchestrator.study.scenario_run import run

    res = run(
        ssp,
        variant=variant,
        scenario="const_20",
        overrides=[f"vehicle.road_seed={seed}"],
        signals=["vehicle.pitch"],
        isolated=True,
    ).raise_for_status()
    t = res.recording.index.to_numpy()
    t0, t1 = res.window
    keep = (t >= t0) & (t <= t1)
    return res.recording["vehicle.pitch"].to_numpy()[keep], res.step_size


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.study_pitch_seeds", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("ssp", nargs="?", default=None)
    ap.add_argument("--out", default="results/pitch_seeds")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    split = (0.0, SPLIT_HZ, BANDS[-1])
    rows = {}
    for seed in SEEDS:
        row = {}
        for label, variant in (("passive", "Passive"), ("dmpc", "SystemStructure")):
            x, dt = _pitch(args.ssp, variant, seed)
            row[label] = {
                "rms": float(np.sqrt(np.mean(x**2))),
                "bands": band_rms(x, dt, BANDS).tolist(),
                "split": band_rms(x, dt, split).tolist(),
            }
            row[label]["low"] = row[label]["split"][0]
            print(f"seed {seed} {label}: pitch RMS {row[label]['rms'] * 1e3:.3f} mrad", file=sys.stderr)
        rows[seed] = row
    lines = [
        "# DMPC pitch reduction at 20 m/s on three road seeds, by frequency band",
        "",
        f"Pitch RMS over 1–10 s (mrad) below and above {SPLIT_HZ:g} Hz (DFT of the window; the two "
        "squares add up to the total).",
        "",
        f"| seed | passive | DMPC | reduction | passive < {SPLIT_HZ:g} Hz (share of variance) "
        f"| DMPC < {SPLIT_HZ:g} Hz | reduction | passive > {SPLIT_HZ:g} Hz | DMPC > {SPLIT_HZ:g} Hz |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for seed, row in rows.items():
        p, d = row["passive"], row["dmpc"]
        share = p["split"][0] ** 2 / p["rms"] ** 2
        red, red_low = (100 * (1 - d[k] / p[k]) for k in ("rms", "low"))
        cells = [
            f"{p['rms'] * 1e3:.3f}",
            f"{d['rms'] * 1e3:.3f}",
            f"{red:+.1f} %",
            f"{p['low'] * 1e3:.3f} ({100 * share:.0f} %)",
            f"{d['low'] * 1e3:.3f}",
            f"{red_low:+.1f} %",
            f"{p['split'][1] * 1e3:.3f}",
            f"{d['split'][1] * 1e3:.3f}",
        ]
        lines.append(f"| {seed} | " + " | ".join(cells) + " |")
    (out / "pitch_seeds.md").write_text("\n".join(lines) + "\n")
    (out / "pitch_seeds.json").write_text(
        json.dumps({"bands_hz": BANDS, "split_hz": SPLIT_HZ, "seeds": rows}, indent=1)
    )
    plot(rows, out / "pitch_seeds.png")
    print("\n".join(lines))
    return 0


def plot(rows: dict, path: Path) -> None:
    from orchestrator.study.plots import figure

    fig = figure(figsize=(12.0, 4.0))
    axes = fig.subplots(1, len(rows), sharey=True)
    centres = np.arange(len(BANDS) - 1)
    labels = [f"{lo:g}–{hi:g}" for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True)]
    for ax, (seed, row) in zip(np.atleast_1d(axes), rows.items(), strict=True):
        ax.bar(centres - 0.2, np.array(row["passive"]["bands"]) * 1e3, 0.4, label="passive", color="0.6")
        ax.bar(centres + 0.2, np.array(row["dmpc"]["bands"]) * 1e3, 0.4, label="DMPC", color="C0")
        ax.set_xticks(centres, labels, rotation=60, fontsize=7)
        ax.axvline(BANDS.index(SPLIT_HZ) - 0.5, color="C3", lw=0.8, ls=":")
        red = 100 * (1 - row["dmpc"]["rms"] / row["passive"]["rms"])
        ax.set_title(f"seed {seed}: pitch RMS −{red:.1f} %", fontsize=9)
        ax.set_xlabel("band (Hz)", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("pitch RMS in the band (mrad)")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.suptitle("20 m/s, class B: the DMPC takes pitch out below 1.2 Hz and adds some above it", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
