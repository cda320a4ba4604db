"""``tuning.md`` and ``pareto.png`` from the report of :mod:`benchmarks.tune_dmpc`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .search import pareto_mask
from .study_controllers import KEYS, LABELS, PAPER, TARGETS, reductions

__all__ = ["write_report", "worst_misses"]

SCENARIO_TITLE = {
    "const_20": "constant 20 m/s (Table 2)",
    "accel_0_5": "uniform acceleration 0–5 m/s (Table 1)",
}


def _paper_reductions(scenario: str, column: int) -> dict[str, float]:
    table = PAPER[scenario]
    return reductions({k: v[column] for k, v in table.items()}, {k: v[0] for k, v in table.items()})


def worst_misses(red: dict[str, dict[str, float]]) -> list[tuple[str, str, float]]:
    """(scenario, metric, points below the target) of every missed target, worst first."""
    misses = [
        (scen, k, target - red[scen][k])
        for scen, targets in TARGETS.items()
        for k, target in targets.items()
        if red[scen][k] < target
    ]
    return sorted(misses, key=lambda m: -m[2])


def _table(seed_rows: dict, scenario: str) -> list[str]:
    head = "| metric | passive | PID ↓ | DMPC ↓ | target | paper passive | paper PID ↓ |"
    lines = [head, "|" + "---|" * 7]
    paper_pid = _paper_reductions(scenario, 1)
    for k in KEYS:
        passive = [seed_rows[s]["passive"][scenario][k] for s in sorted(seed_rows)]
        pid = [seed_rows[s]["pid_red"][scenario][k] for s in sorted(seed_rows)]
        dmpc = [seed_rows[s]["dmpc_red"][scenario][k] for s in sorted(seed_rows)]
        scale = {"sd_rms": 100.0, "re_rms": 1000.0}.get(k, 1.0)
        target = TARGETS[scenario][k]
        lines.append(
            f"| {LABELS[k]} | {' / '.join(f'{p * scale:.4g}' for p in passive)} | "
            f"{' / '.join(f'{v:+.1f}' for v in pid)} % | {' / '.join(f'{v:+.1f}' for v in dmpc)} % | "
            f"≥ {target:+.1f} % | {PAPER[scenario][k][0]:.4g} | "
            f"{paper_pid[k]:+.1f} % |"
        )
    return lines


def write_report(report: dict, out: Path) -> None:
    seeds = {int(s): v for s, v in report["seeds"].items()}

    def params(d: dict) -> str:
        return ", ".join(f"{k.split('.')[1]} = {v:.4g}" for k, v in d.items())

    batches = ", ".join(f"{b['name']} {b['runs']}" for b in report["batches"])
    pid, dmpc = report["pid"], report["dmpc"]
    lines = [
        "# DMPC tuning on the coupled co-simulation",
        "",
        f"{report['runs']} co-simulations in {report['wall_s']:.0f} s wall (runs per batch: {batches}). "
        "Reductions against passive (positive = better); values per road seed 1 / 2 / 3.",
        "",
        f"PID: {params(pid['parameters'])} (squared distance of its Table 2 reductions to the paper's "
        f"PID column {pid['distance']:.1f} points²).",
        "",
        f"DMPC: {params(dmpc['parameters'])}; shortfall {dmpc['shortfall']:.1f} points on seed 1 "
        f"(the defaults: {dmpc['default_shortfall']:.1f}); seeds 2, 3: {seeds[2]['shortfall']:.1f}, "
        f"{seeds[3]['shortfall']:.1f}.",
        "",
    ]
    for scen in TARGETS:
        lines += [f"### {SCENARIO_TITLE[scen]}", "", *_table(seeds, scen), ""]
    misses = worst_misses(seeds[1]["dmpc_red"])
    lines += [
        "Targets missed on seed 1: " + (", ".join(f"{s} {k} by {m:.1f}" for s, k, m in misses) or "none"),
        "",
    ]
    (out / "tuning.md").write_text("\n".join(lines))
    plot_pareto(report, seeds[1]["dmpc_red"], out / "pareto.png", misses)


def plot_pareto(report: dict, tuned: dict, path: Path, misses) -> None:
    """The centralised MPC's reductions on the two most-missed metrics (per scenario), every
    design point, the non-dominated ones joined, the tuned DMPC (``tuned``: its reductions per
    scenario) and the paper's target."""
    from orchestrator.study.plots import figure

    pairs = []
    for scen in TARGETS:
        missed = [k for s, k, _ in misses if s == scen]
        ranked = missed + [
            k for k in ("bva_rms", "roll_rms", "re_rms", "sd_rms", "pitch_rms") if k not in missed
        ]
        pairs.append((scen, ranked[0], ranked[1]))
    fig = figure(figsize=(6.0 * len(pairs), 4.8))
    axes = fig.subplots(1, len(pairs))
    for ax, (scen, kx, ky) in zip(np.atleast_1d(axes), pairs, strict=True):
        pts = np.array(
            [[c["reductions"][scen][kx], c["reductions"][scen][ky]] for c in report["centralised"]]
        )
        front = pareto_mask(pts)
        ax.scatter(pts[:, 0], pts[:, 1], s=14, color="0.6", label="centralised MPC, design points")
        f = pts[front][np.argsort(pts[front][:, 0])]
        ax.plot(f[:, 0], f[:, 1], "o-", color="C0", label="its Pareto front (these two metrics)")
        d = tuned[scen]
        ax.plot(d[kx], d[ky], "s", color="C2", ms=9, label="tuned DMPC")
        ax.plot(TARGETS[scen][kx], TARGETS[scen][ky], "*", color="C3", ms=15, label="paper's DMPC")
        ax.axvline(TARGETS[scen][kx], color="C3", lw=0.8, ls=":")
        ax.axhline(TARGETS[scen][ky], color="C3", lw=0.8, ls=":")
        ax.set_xlabel(f"{LABELS[kx].split(' (')[0]}: reduction against passive (%)")
        ax.set_ylabel(f"{LABELS[ky].split(' (')[0]}: reduction against passive (%)")
        ax.set_title(SCENARIO_TITLE[scen])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
