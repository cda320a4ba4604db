"""Controller study: the paper's Tables 1 and 2 in the linear-car harness, and the weight trade-off.

``python -m benchmarks.study_controllers [--out DIR] [--samples N] [--quick]``

Harness (``benchmarks.linear_car.simulate_car``): the shared linear vertical model with the UEF as a
linear negative stiffness (2.25 MN/m), exact ZOH at 1 ms, road ``RoadSpec()`` (ISO 8608 class B,
seed 1, independent tracks) sampled along the travelled distance, the paper scenarios
``const_20`` (metrics over 1-10 s) and ``accel_0_5`` (0→5 m/s at 1 m/s², then 1 s, metrics over
0-6 s). Controllers in the loop: passive, the PID, the DMPC (four OSQP corner QPs, the default),
the centralised MPC of the same cost; each output applies one 1 ms step after its sample (the
delay of an FMU that computes in doStep). RMS over the corners' quadratic mean for SD, TDL, RE.

Not the coupled co-simulation: no Magic Formula tyre, no motor force, no nonlinear UEF. The final
numbers are to be confirmed there.

Writes ``tables.md``, ``results.json`` and ``controller-tradeoff.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from fmus.models.dmpc import DmpcParams, vehicle_controller
from fmus.models.pid import PidController
from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.scenario import PAPER_SCENARIOS
from orchestrator.study.metrics import METRIC_KEYS as KEYS
from orchestrator.study.paper.findings import PAPER_MIN_REDUCTION
from orchestrator.study.paper.tables import PAPER_TABLE_1, PAPER_TABLE_2

from .linear_car import car_metrics, simulate_car

__all__ = ["KEYS", "TARGETS", "main", "reductions", "run_table"]

LABELS = {
    "bva_rms": "Body acceleration (m/s²)",
    "sd_rms": "Suspension deflection (cm)",
    "tdl_rms": "Tyre dynamic load (N)",
    "roll_rms": "Body roll angle (rad)",
    "pitch_rms": "Body pitch angle (rad)",
    "re_rms": "Relative eccentricity (mm)",
}
SCALE = {"sd_rms": 100.0, "re_rms": 1000.0}  # to the paper's units
# Minimum reductions against passive (%): the paper's DMPC reductions (orchestrator.study.paper.findings);
# TDL: no worse than +10 %.
TARGETS = {
    scen: {k: -10.0 if k == "tdl_rms" else targets[k] for k in KEYS}
    for scen, targets in PAPER_MIN_REDUCTION.items()
}
# the paper's values (Tables 2 and 1): passive, PID, DMPC
PAPER = {"const_20": PAPER_TABLE_2, "accel_0_5": PAPER_TABLE_1}


def reductions(metrics: dict, passive: dict) -> dict[str, float]:
    """Per-cent reduction against passive (positive = better)."""
    return {k: 100.0 * (1.0 - metrics[k] / passive[k]) for k in KEYS}


def linear_law(ctrl):
    """The DMPC's unconstrained first move as a linear law (for fast weight sweeps)."""
    kx, kw = ctrl.unconstrained_gains()

    def law(meas, lookahead):
        x0, w = ctrl.vectors(meas)
        if lookahead > 0:
            x0 = ctrl.predict(x0, law.u, w, lookahead)
        law.u = np.clip(-kx @ x0 - kw @ w, -ctrl.params.u_max, ctrl.params.u_max)
        return law.u

    law.u = np.zeros(4)
    return law


def _run(law, road, name, period):
    return car_metrics(simulate_car(law, road, PAPER_SCENARIOS[name], period=period))


def run_table(road, name: str, dmpc: DmpcParams | None = None) -> dict:
    """Passive, PID, DMPC (distributed QPs) and centralised MPC on one scenario."""
    dmpc = DmpcParams() if dmpc is None else dmpc
    out = {"passive": _run(None, road, name, 1e-3)}
    pid = PidController()
    out["pid"] = _run(pid.control, road, name, pid.params.period)
    for label, params in (("dmpc", dmpc), ("central", replace(dmpc, mode="centralised"))):
        ctrl = vehicle_controller(params)
        t0 = time.perf_counter()
        out[label] = _run(ctrl.control, road, name, params.period)
        out[label]["qp_failures"] = ctrl.qp_failures
        out[label]["wall_s"] = time.perf_counter() - t0
    return out


def table_markdown(name: str, res: dict) -> str:
    base = res["passive"]
    rp, rd, rc = (reductions(res[k], base) for k in ("pid", "dmpc", "central"))
    tgt = TARGETS[name]
    lines = [
        f"### {name} (linear-car harness)",
        "",
        "| metric | passive | PID | PID % | DMPC | DMPC % | target % | met | DMPC > PID | centralised % |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k in KEYS:
        s = SCALE.get(k, 1.0)
        met = "yes" if rd[k] >= tgt[k] else "NO"
        beats = "yes" if rd[k] > rp[k] else "NO"
        values = f"{base[k] * s:.4g} | {res['pid'][k] * s:.4g} | {rp[k]:+.1f} | {res['dmpc'][k] * s:.4g}"
        lines.append(
            f"| {LABELS[k]} | {values} | {rd[k]:+.1f} | ≥ {tgt[k]:+.1f} | {met} | {beats} | {rc[k]:+.1f} |"
        )
    lines.append(
        f"\nActive force RMS: PID {res['pid']['f_rms']:.0f} N, DMPC {res['dmpc']['f_rms']:.0f} N "
        f"(max {res['dmpc']['f_max']:.0f} N); QP failures: DMPC {res['dmpc']['qp_failures']}, "
        f"centralised {res['central']['qp_failures']}."
    )
    paper = PAPER[name]
    lines.append(
        "Paper (passive / PID / DMPC): "
        + "; ".join(f"{k.split('_')[0]} {v[0]:g} / {v[1]:g} / {v[2]:g}" for k, v in paper.items())
    )
    return "\n".join(lines)


def tradeoff(road, samples: int, rng_seed: int = 0) -> dict:
    """Random normalisation scales (log-uniform, one decade either side of the defaults) with the
    unconstrained law on both scenarios; also one-parameter sweeps of ref_roll and ref_re."""
    d = DmpcParams()
    base = {n: _run(None, road, n, 1e-3) for n in TARGETS}
    rng = np.random.default_rng(rng_seed)
    cloud = []
    for _ in range(samples):
        f = 10.0 ** rng.uniform(-1.0, 1.0, 6)
        p = replace(
            d,
            y_ref_body=tuple(np.array(d.y_ref_body) * f[:3]),
            y_ref_corner=tuple(np.array(d.y_ref_corner) * f[3:]),
        )
        ctrl = vehicle_controller(p)
        cloud.append([reductions(_run(linear_law(ctrl), road, n, p.period), base[n]) for n in TARGETS])
    sweeps = {}
    for name, idx, field in (("ref_roll", 2, "y_ref_body"), ("ref_re", 1, "y_ref_corner")):
        rows = []
        for f in np.geomspace(0.1, 10.0, 13):
            ref = list(getattr(d, field))
            ref[idx] *= f
            p = replace(d, **{field: tuple(ref)})
            ctrl = vehicle_controller(p)
            rows.append(
                (f, [reductions(_run(linear_law(ctrl), road, n, p.period), base[n]) for n in TARGETS])
            )
        sweeps[name] = rows
    return {"cloud": cloud, "sweeps": sweeps}


def plot_tradeoff(data: dict, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(TARGETS)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    # (a) roll vs SD, both scenarios, random scales
    ax = axes[0]
    for j, (name, colour) in enumerate(zip(names, ("tab:blue", "tab:red"), strict=True)):
        sd = [c[j]["sd_rms"] for c in data["cloud"]]
        roll = [c[j]["roll_rms"] for c in data["cloud"]]
        ax.scatter(sd, roll, s=8, alpha=0.5, color=colour, label=f"{name}: random scales")
        t = TARGETS[name]
        ax.axvline(t["sd_rms"], color=colour, ls="--", lw=1)
        ax.axhline(t["roll_rms"], color=colour, ls="--", lw=1)
    ax.set_xlim(-60, 60)
    ax.set_ylim(-20, 100)
    ax.set_xlabel("SD reduction (%)")
    ax.set_ylabel("roll reduction (%)")
    ax.set_title("roll vs suspension deflection\n(targets dashed: both must lie above-right)")
    ax.legend(fontsize=8)
    # (b) sweep of the roll scale, 0-5 m/s
    for ax, key, title in ((axes[1], "ref_roll", "roll scale"), (axes[2], "ref_re", "RE scale")):
        rows = data["sweeps"][key]
        f = [r[0] for r in rows]
        for metric, colour in zip(KEYS, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False):
            ax.semilogx(f, [r[1][1][metric] for r in rows], "-o", ms=3, color=colour, label=metric[:-4])
            ax.axhline(TARGETS["accel_0_5"][metric], color=colour, ls=":", lw=1)
        ax.axvline(1.0, color="k", lw=0.5)
        ax.set_ylim(-40, 80)
        ax.set_xlabel(f"{title} / default")
        ax.set_ylabel("reduction vs passive, accel 0-5 m/s (%)")
        ax.set_title(f"0-5 m/s: sweep of the {title} (targets dotted)")
        ax.legend(fontsize=8, ncol=2)
    fig.suptitle(
        "DMPC weights (paper structure, normalisation scales varied), linear-car harness, unconstrained law"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.study_controllers", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--out", default="results/controllers")
    parser.add_argument(
        "--samples", type=int, default=200, help="random weight samples for the trade-off plot"
    )
    parser.add_argument("--quick", action="store_true", help="tables only, no trade-off plot")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    road = RoadProfile(RoadSpec())
    results, text = {}, []
    for name in TARGETS:
        results[name] = run_table(road, name)
        text.append(table_markdown(name, results[name]))
        print(text[-1], "\n", flush=True)
    (out / "tables.md").write_text("\n\n".join(text) + "\n")
    if not args.quick:
        data = tradeoff(road, args.samples)
        plot_tradeoff(data, out / "controller-tradeoff.png")
        results["tradeoff"] = {
            "cloud": data["cloud"],
            "sweeps": {k: [(f, r) for f, r in v] for k, v in data["sweeps"].items()},
        }
        best = max(data["cloud"], key=lambda c: min(c[1][k] - TARGETS["accel_0_5"][k] for k in KEYS))
        margin = min(best[1][k] - TARGETS["accel_0_5"][k] for k in KEYS)
        print(f"accel_0_5: best worst-margin over {args.samples} random scale sets: {margin:+.1f} points")
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
