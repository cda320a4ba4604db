"""The co-simulation accuracy study of ``docs/model.md``: every variant on ``const_20`` and
``accel_0_5``, macro steps 2, 1 and 0.5 ms, every master algorithm with the interface-Jacobian
coupling and Gauss-Seidel with the plain ZOH, against the monolithic reference.

``python -m benchmarks.study_convergence [SSP] [--out DIR] [--from DIR] [--workers N]``

Each case is ``iwm-cosim convergence --variant V --scenario S --steps 0.002,0.001,0.0005 --out
DIR/V_S``; ``--from DIR`` re-reads those folders' ``convergence.json`` instead of running. Writes
``tables.md`` (worst relative error per run and the full table per case) and
``re-vs-step.png`` (RE relative error against macro step) to ``--out``. ≈30 min on 2 cores.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .studies import CASES, KEYS, NAME, SCENARIOS, parse_study_args, study_parser

__all__ = ["CASES", "STEPS", "main"]

STEPS = (2e-3, 1e-3, 5e-4)


def run_case(job: tuple[str, str, str, str]) -> dict:
    from orchestrator.cli import main as cli

    ssp, variant, scenario, out = job
    code = cli(
        ["convergence", ssp, "--variant", variant, "--scenario", scenario, "--steps"]
        + [",".join(f"{h:g}" for h in STEPS), "--out", out]
    )
    if code != 0:
        raise RuntimeError(f"convergence {variant} {scenario} failed (exit {code})")
    return json.loads((Path(out) / "convergence.json").read_text())


ALGORITHMS = ("gauss-seidel", "jacobi", "jacobi-ordered")


def _runs(st: dict, algorithm: str, coupling: str) -> list[dict]:
    return sorted(
        (
            r
            for r in st["runs"]
            if (r.get("algorithm", "gauss-seidel"), r["coupling"]) == (algorithm, coupling)
        ),
        key=lambda r: -r["step"],
    )


def tables(studies: dict) -> str:
    lines = ["#### Worst |relative error| over the six metrics, pooled / worst corner (%)", ""]
    lines += [
        "| scenario | variant | algorithm | coupling | "
        + " | ".join(f"H = {h * 1e3:g} ms" for h in STEPS)
        + " |"
    ]
    lines += ["|---" * (4 + len(STEPS)) + "|"]
    for (variant, scenario), st in studies.items():
        for coupling in ("jacobian", "zoh"):
            for algorithm in ALGORITHMS:
                by = {r["step"]: r for r in _runs(st, algorithm, coupling)}
                if not by:
                    continue
                cells = [
                    f"{100 * by[h]['max_abs_rel_err']:.3f} / {100 * by[h]['max_abs_rel_err_corner']:.3f}"
                    if h in by
                    else "–"
                    for h in STEPS
                ]
                lines.append(
                    f"| {scenario} | {NAME[variant]} | {algorithm} | {coupling} | " + " | ".join(cells) + " |"
                )
    for (variant, scenario), st in studies.items():
        lines += ["", f"#### {NAME[variant]}, {scenario} ({st['stop_time']:g} s): relative error (%)", ""]
        lines += ["| algorithm | coupling | H (ms) | " + " | ".join(k[:-4] for k in KEYS) + " | wall (s) |"]
        lines += ["|---" * (4 + len(KEYS)) + "|"]
        for r in st["runs"]:
            errs = " | ".join(f"{100 * r['rel_err'][k]:+.3f}" for k in KEYS)
            lines.append(
                f"| {r.get('algorithm', 'gauss-seidel')} | {r['coupling']} | {r['step'] * 1e3:g} | {errs} | "
                f"{r['wall_s']:.1f} |"
            )
        ref = " | ".join(f"{st['reference'][k]:.4g}" for k in KEYS)
        lines.append(
            f"| reference | | {st['reference_step'] * 1e3:g} | {ref} | {st['reference_wall_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def plot(studies: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SCENARIOS), figsize=(12, 5.4))
    markers = {"Passive": "o", "Pid": "s", "SystemStructure": "^"}
    colors = {"gauss-seidel": "tab:blue", "jacobi": "tab:red", "jacobi-ordered": "tab:green"}
    for ax, scenario in zip(axes, SCENARIOS, strict=True):
        for (variant, sc), st in studies.items():
            if sc != scenario:
                continue
            for algorithm, coupling, ls in [(a, "jacobian", "-") for a in ALGORITHMS] + [
                ("gauss-seidel", "zoh", "--")
            ]:
                runs = _runs(st, algorithm, coupling)
                if not runs:
                    continue
                ax.loglog(
                    [r["step"] * 1e3 for r in runs],
                    [max(abs(r["rel_err"]["re_rms"]), 1e-6) * 100 for r in runs],
                    ls,
                    marker=markers[variant],
                    color=colors[algorithm] if coupling == "jacobian" else "0.4",
                    mfc="none" if coupling == "zoh" else colors[algorithm],
                    label=f"{NAME[variant]}, {algorithm}" + (", zoh" if coupling == "zoh" else ""),
                )
        ax.axhline(1.0, color="k", lw=0.8, ls=":")
        ax.set_title(f"{scenario}: RE RMS error against the monolithic reference", fontsize=10)
        ax.set_xlabel("macro step H (ms)")
        ax.set_xticks([h * 1e3 for h in STEPS], [f"{h * 1e3:g}" for h in STEPS])
        ax.minorticks_off()
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("|RE RMS relative error| (%)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7.5, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = study_parser(
        "study_convergence", __doc__.splitlines()[0], ssp="build/ssp/IwmEv.ssp", out="results/convergence"
    )
    parser.add_argument("--from", dest="source", help="read DIR/<variant>_<scenario>/convergence.json")
    args, out = parse_study_args(parser, argv)
    if args.source:
        src = Path(args.source)
        studies = {c: json.loads((src / f"{c[0]}_{c[1]}" / "convergence.json").read_text()) for c in CASES}
    else:
        jobs = [(args.ssp, v, s, str(out / f"{v}_{s}")) for v, s in CASES]
        with ProcessPoolExecutor(args.workers) as pool:
            studies = dict(zip(CASES, pool.map(run_case, jobs), strict=True))
    text = tables(studies)
    (out / "tables.md").write_text(text)
    plot(studies, out / "re-vs-step.png")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
