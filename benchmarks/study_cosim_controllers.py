"""Controller study in the coupled co-simulation: Tables 1 and 2, the fast-mode filter sweep and
the weight trade-off.

``python -m benchmarks.study_cosim_controllers [SSP] [--out DIR] [--filters LIST] [--factors LIST]
[--no-weights] [--workers N]``

Runs the ``Passive``, ``Pid`` and ``SystemStructure`` (DMPC) variants of the SSP on ``const_20``
and ``accel_0_5`` at the default macro step; then the DMPC with ``fast_filter`` swept over
``--filters``, and (unless ``--no-weights``) with each output's normalising scale (``ref_acc``,
``ref_pitch``, ``ref_roll``, ``ref_sd``, ``ref_re``, ``ref_td``; a smaller scale is a larger
weight) multiplied in turn by each of ``--factors``, the rest at their defaults. Everything the
study reports comes from these runs. Unlike ``study_controllers`` (the linear-car harness), this
is the real coupled model: Magic Formula tyres, nonlinear UEF with the motor's 2·f_e force,
drives, road.

Writes ``tables.md``, ``results.json``, ``dmpc-fast-filter.png`` and ``dmpc-weights.png`` to
``--out``.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from fmus.models.dmpc import DMPC_PARAMETERS, DmpcParams

from .studies import parse_study_args, study_parser
from .study_controllers import KEYS, LABELS, SCALE, TARGETS, reductions

__all__ = ["main", "run_one"]

SCENARIOS = tuple(TARGETS)
DEFAULT_FILTER = DmpcParams().fast_mode_filter
SCALES = ("ref_acc", "ref_pitch", "ref_roll", "ref_sd", "ref_re", "ref_td")


def default_value(name: str) -> float:
    """The DMPC FMU parameter's default, from :class:`DmpcParams` (one source of truth)."""
    field, _ = DMPC_PARAMETERS[name]
    if isinstance(field, tuple):
        return float(getattr(DmpcParams(), field[0])[field[1]])
    return float(getattr(DmpcParams(), field))


def run_one(job: tuple[str, str, str, tuple[tuple[str, float], ...]]) -> tuple[tuple, dict]:
    """One co-simulation run: ``(ssp, variant, scenario, ((controller parameter, value), ...))``
    → metrics."""
    from orchestrator.study.scenario_run import run

    ssp, variant, scenario, settings = job
    overrides = [f"controller.{k}={v!r}" for k, v in settings]
    res = run(ssp, variant=variant, scenario=scenario, overrides=overrides).raise_for_status()
    return job, res.metrics


def table_markdown(name: str, passive: dict, pid: dict, dmpc: dict, gamma: float) -> str:
    rp, rd = reductions(pid, passive), reductions(dmpc, passive)
    lines = [
        f"### {name} (co-simulation, DMPC fast_filter = {gamma:g})",
        "",
        "| metric | passive | PID | PID % | DMPC | DMPC % | target % | met | DMPC > PID |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k in KEYS:
        s, t = SCALE.get(k, 1.0), TARGETS[name][k]
        lines.append(
            f"| {LABELS[k]} | {passive[k] * s:.4g} | {pid[k] * s:.4g} | {rp[k]:+.1f} | "
            f"{dmpc[k] * s:.4g} | {rd[k]:+.1f} | {'≥ ' if t >= 0 else 'no worse than '}{abs(t):g} | "
            f"{'yes' if rd[k] >= t else '**no**'} | {'yes' if rd[k] > rp[k] else '**no**'} |"
        )
    return "\n".join(lines)


def plot_filter_sweep(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SCENARIOS), figsize=(11, 4.2), sharey=True)
    for ax, name in zip(axes, SCENARIOS, strict=True):
        res = results[name]
        gammas = sorted(float(g) for g in res["dmpc"])
        red = [reductions(res["dmpc"][repr(g)], res["passive"]) for g in gammas]
        rp = reductions(res["pid"], res["passive"])
        for k, style in zip(KEYS, ("o-", "s-", "^-", "v-", "D-", "P-"), strict=True):
            line = ax.plot(gammas, [r[k] for r in red], style, label=LABELS[k].split(" (")[0])[0]
            ax.axhline(rp[k], color=line.get_color(), lw=0.8, ls=":")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.axvline(DEFAULT_FILTER, color="grey", lw=0.8, ls="--")
        ax.set_title(f"{name}: DMPC against passive (dotted: PID)")
        ax.set_xlabel("fast_filter γ (fraction of stator-rotor ringing removed)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("reduction against passive (%)")
    axes[-1].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_weight_sweeps(results: dict, factors: list[float], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SCENARIOS), len(SCALES), figsize=(16, 6.5), sharex=True, sharey="row")
    styles = ("o-", "s-", "^-", "v-", "D-", "P-")
    for row, name in enumerate(SCENARIOS):
        res = results[name]
        for col, scale in enumerate(SCALES):
            ax = axes[row, col]
            red = [reductions(res["weights"][scale][repr(f)], res["passive"]) for f in factors]
            for k, style in zip(KEYS, styles, strict=True):
                label = LABELS[k].split(" (")[0]
                line = ax.semilogx(factors, [r[k] for r in red], style, ms=4, label=label)[0]
                t = TARGETS[name][k]
                if t > 0:
                    ax.axhline(t, color=line.get_color(), lw=0.8, ls=":")
            ax.axhline(0.0, color="k", lw=0.8)
            ax.axvline(1.0, color="grey", lw=0.8, ls="--")
            ax.set_ylim(-40, 70)  # a few far-off points (heavy tyre-load weight) fall below
            ax.set_title(f"{name}: {scale} × factor", fontsize=9)
            ax.grid(alpha=0.3)
            if row == len(SCENARIOS) - 1:
                ax.set_xlabel("scale factor (< 1: heavier weight)")
            ax.set_xticks(factors, [f"{f:g}" for f in factors])
            ax.minorticks_off()
        axes[row, 0].set_ylabel("DMPC reduction vs passive (%)\n(dotted: the paper's target)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(KEYS), fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = study_parser(
        "study_cosim_controllers",
        __doc__.splitlines()[0],
        ssp="build/ssp/IwmEv.ssp",
        out="results/cosim-controllers",
    )
    parser.add_argument("--filters", default="0,0.5,0.7,0.85,0.9,1", help="fast_filter values")
    parser.add_argument("--factors", default="0.25,0.5,1,2,4", help="factors on each output scale")
    parser.add_argument("--no-weights", action="store_true", help="skip the weight sweeps")
    args, out = parse_study_args(parser, argv)
    gammas = sorted({float(g) for g in args.filters.split(",")} | {DEFAULT_FILTER})
    factors = [] if args.no_weights else sorted({float(f) for f in args.factors.split(",")} | {1.0})
    jobs, keys = [], []
    for s in SCENARIOS:
        for v in ("Passive", "Pid"):
            jobs.append((args.ssp, v, s, ()))
            keys.append((s, "passive" if v == "Passive" else "pid", None, None))
        for g in gammas:
            jobs.append((args.ssp, "SystemStructure", s, (("fast_filter", g),)))
            keys.append((s, "dmpc", None, repr(g)))
        for scale in SCALES:
            for f in factors:
                if f != 1.0:
                    jobs.append((args.ssp, "SystemStructure", s, ((scale, default_value(scale) * f),)))
                    keys.append((s, "weights", scale, repr(f)))
    results = {s: {"dmpc": {}, "weights": {k: {} for k in SCALES}} for s in SCENARIOS}
    with ProcessPoolExecutor(args.workers) as pool:
        for i, ((_, variant, scenario, settings), metrics) in enumerate(pool.map(run_one, jobs), 1):
            extra = " ".join(f"{k}={v:g}" for k, v in settings)
            print(f"[{i}/{len(jobs)}] {variant} {scenario} {extra}", file=sys.stderr, flush=True)
            s, kind, scale, label = keys[i - 1]
            if kind in ("passive", "pid"):
                results[s][kind] = metrics
            elif kind == "dmpc":
                results[s]["dmpc"][label] = metrics
            else:
                results[s]["weights"][scale][label] = metrics
    for r in results.values():  # the default point of every weight sweep is the default DMPC
        for scale in SCALES:
            r["weights"][scale][repr(1.0)] = r["dmpc"][repr(DEFAULT_FILTER)]
    text = [
        table_markdown(s, r["passive"], r["pid"], r["dmpc"][repr(DEFAULT_FILTER)], DEFAULT_FILTER)
        for s, r in results.items()
    ]
    header = "| scenario | {} | " + " | ".join(k[:-4] for k in KEYS) + " | targets met |"
    rule = "|---" * (len(KEYS) + 3) + "|"

    def row(s, label, m):
        red = reductions(m, results[s]["passive"])
        met = sum(red[k] >= TARGETS[s][k] for k in KEYS)
        return f"| {s} | {label} | " + " | ".join(f"{red[k]:+.1f}" for k in KEYS) + f" | {met}/6 |"

    sweep = ["### DMPC reductions (%) against fast_filter γ", "", header.format("γ"), rule]
    sweep += [row(s, f"{g:g}", r["dmpc"][repr(g)]) for s, r in results.items() for g in gammas]
    text.append("\n".join(sweep))
    if factors:
        wt = ["### DMPC reductions (%) with one output scale × factor", ""]
        wt += [header.format("scale × factor"), rule]
        wt += [
            row(s, f"{scale} × {f:g}", r["weights"][scale][repr(f)])
            for s, r in results.items()
            for scale in SCALES
            for f in factors
        ]
        text.append("\n".join(wt))
    (out / "tables.md").write_text("\n\n".join(text) + "\n")
    print("\n\n".join(text))
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    plot_filter_sweep(results, out / "dmpc-fast-filter.png")
    if factors:
        plot_weight_sweeps(results, factors, out / "dmpc-weights.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
