"""Plain-text tables of the command line's results, with units: a run's metrics, a comparison,
a convergence study, the scenario list."""

from __future__ import annotations

import math

from orchestrator.study.metrics import METRIC_UNITS

__all__ = ["metric_lines", "run_lines", "window_line", "compare_lines", "convergence_lines", "scenario_lines"]


def _unit(key: str) -> str:
    return METRIC_UNITS.get(key, "")


def metric_lines(metrics: dict) -> list[str]:
    """One line per metric (value and SI unit), then one per corner."""
    lines = [f"  {k:14s} {v:.6g} {_unit(k)}" for k, v in metrics.items() if k != "corners"]
    for corner, values in metrics.get("corners", {}).items():
        lines.append(f"  {corner}: " + "  ".join(f"{k} {v:.6g} {_unit(k)}" for k, v in values.items()))
    return lines


def run_lines(result) -> list[str]:
    """What ran (controller, variant, scenario, EMC, overrides, SSP) and how it ended."""
    prov = result.provenance or {}
    controller = prov.get("controller")
    what = f"{controller} ({result.variant})" if controller else result.variant
    lines = [
        f"{what} / {result.scenario or '(no scenario)'} / EMC {'on' if result.emc else 'off'}: "
        f"{result.status}, {result.steps} steps of {result.step_size:g} s in {result.wall_s:.2f} s"
    ]
    if result.overrides:
        lines.append("  overrides: " + ", ".join(result.overrides))
    if prov.get("ssp_sha256"):
        lines.append(f"  SSP {prov['spec']['ssp']} (sha256 {prov['ssp_sha256'][:12]})")
    origin = prov.get("exported_from")
    if origin and origin.get("spec"):
        src = origin["spec"]
        lines.append(
            f"  exported from {src.get('ssp')}: {origin.get('controller') or src.get('variant')}, "
            f"scenario {src.get('scenario') or '(the SSD defaults)'}"
            + "".join(f", --set {o}" for o in src.get("overrides") or ())
        )
    return lines


def window_line(result) -> str:
    """Which window a :class:`~orchestrator.study.scenario_run.RunResult`'s metrics were computed over."""
    if result.window is None:
        return "  no metrics"
    scen = result.scenario_window
    of = f" (scenario's RMS window {scen[0]:g}-{scen[1]:g} s)" if scen else " (the whole recording)"
    return f"  metrics over {result.window[0]:g}-{result.window[1]:g} s{of}"


def compare_lines(report: dict) -> list[str]:
    """A :func:`orchestrator.study.compare.compare` report: per run the metrics, under them the change."""
    keys = list(report["units"])
    ref = report["baseline"]
    where = f"{ref.get('label') or ref['variant']}, EMC {'on' if ref['emc'] else 'off'}" if ref else "nothing"

    def name(row) -> str:
        label = row.get("label") or row["variant"]
        return label if label == row["variant"] else f"{label} ({row['variant']})"

    w = max([20] + [len(name(row)) for row in report["runs"]])
    lines = [
        f"scenario {report['scenario']}; change against {where}",
        f"{'controller (variant)':{w}s} {'EMC':4s} " + " ".join(f"{k:>14s}" for k in keys) + "  status",
        f"{'':{w + 5}s} " + " ".join(f"{'[' + _unit(k) + ']':>14s}" for k in keys),
    ]
    for row in report["runs"]:
        vals = " ".join(f"{row['metrics'].get(k, math.nan):14.6g}" for k in keys)
        lines.append(f"{name(row):{w}s} {'on' if row['emc'] else 'off':4s} {vals}  {row['status']}")
        if "change_pct" in row:
            pct = " ".join(
                f"{row['change_pct'][k]:+13.2f}%" if row["change_pct"].get(k) is not None else f"{'-':>14s}"
                for k in keys
            )
            lines.append(f"{'':{w + 5}s} {pct}")
    return lines


def convergence_lines(study: dict) -> list[str]:
    """A convergence study: each run's relative error per metric, and the reference's values."""
    keys = [k for k in study["reference"] if k != "corners"]
    lines = [
        f"{study.get('controller', study['variant'])} ({study['variant']}) / {study['scenario']} / "
        f"{study['stop_time']:g} s; "
        f"default step {1e3 * study['default_step']:g} ms; reference step {study['reference_step']:g} s",
        f"{'algorithm':14s} {'coupling':9s} {'H [ms]':>7s} "
        + " ".join(f"{k:>11s}" for k in keys)
        + f" {'corners':>11s}  (relative error, %; corners: the worst corner's worst)",
    ]
    for r in study["runs"]:
        errs = " ".join(
            f"{100 * r['rel_err'][k]:+11.3f}" if r["rel_err"].get(k) is not None else f"{'-':>11s}"
            for k in keys
        )
        corner = r.get("max_abs_rel_err_corner")
        tail = f"{100 * corner:11.3f}" if corner is not None else f"{'-':>11s}"
        lines.append(f"{r.get('algorithm', ''):14s} {r['coupling']:9s} {1e3 * r['step']:7.3g} {errs} {tail}")
    lines.append(f"{'reference':32s} " + " ".join(f"{study['reference'][k]:11.4g}" for k in keys))
    lines.append(f"{'':32s} " + " ".join(f"{'[' + _unit(k) + ']':>11s}" for k in keys))
    return lines


def scenario_lines(rows: list[dict]) -> list[str]:
    """The scenario list: kind, speeds, duration and RMS window of each."""
    lines = []
    for r in rows:
        if "kind" in r:
            lines.append(
                f"{r['name']:14s} {r['kind']:9s} {r['v_start']:5.1f} -> {r['v_end']:5.1f} m/s  "
                f"{r['duration']:5.1f} s  RMS window {r['window'][0]:g}-{r['window'][1]:g} s"
            )
        else:
            lines.append(r["name"])
    return lines
