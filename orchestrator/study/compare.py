"""``iwm-cosim compare``: one scenario over several variants, EMC on, off or both, each metric's
change against a baseline (passive with EMC on when compared, else the first run that worked)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from orchestrator.core.errors import UserError
from orchestrator.study.metrics import METRIC_UNITS, percent_change

__all__ = ["EMC_CHOICES", "compare", "overrides_per_variant", "run_labels"]

EMC_CHOICES = {"both": (True, False), "on": (True,), "off": (False,)}


def overrides_per_variant(
    ssp, variants: list[str], assignments: list[str], note: Callable[[str], None] | None = None
) -> dict[str, list[str]]:
    """``--set`` assignments for each variant: one for a component a variant lacks (the controller
    of ``Passive``) is left out of that variant's runs, with a ``note``; one naming a component no
    compared variant has is bad input."""
    from orchestrator.core.manipulator import parse_assignment
    from orchestrator.core.ssp.read import open_ssp, read_system

    archive, _ = open_ssp(ssp)
    with archive:
        components = {v: {c.name for c in read_system(archive, v).components} for v in variants}
    out = {v: [] for v in variants}
    for text in assignments:
        comp = parse_assignment(text)[0]
        having = [v for v in variants if comp in components[v]]
        if not having:
            raise UserError(f"--set {text!r}: no compared variant has a component {comp!r}")
        for v in having:
            out[v].append(text)
        for v in sorted(set(variants) - set(having)):
            if note is not None:
                note(f"--set {text} not applied to {v} (no {comp!r})")
    return out


def run_labels(results, with_emc: bool = False) -> list[str]:
    """The compared runs' names in tables and legends: each one's controller (``DMPC``), with
    its variant where two variants have the same controller, and its EMC when both are compared."""
    names = [r.provenance.get("controller") or r.variant for r in results]
    variants_of = {n: {r.variant for r, m in zip(results, names, strict=True) if m == n} for n in names}
    names = [
        n if len(variants_of[n]) == 1 else f"{n} ({r.variant})" for r, n in zip(results, names, strict=True)
    ]
    if with_emc:
        names = [f"{n}, EMC {'on' if r.emc else 'off'}" for r, n in zip(results, names, strict=True)]
    return names


def compare(
    ssp: str | Path | None = None,
    *,
    scenario: str,
    variants: list[str] | None = None,
    emc: str = "on",
    overrides: list[str] = (),
    progress: Callable[[str], Callable | None] | None = None,
    note: Callable[[str], None] | None = None,
    recordings: dict | None = None,
    **options,
) -> dict:
    """Run ``scenario`` for every variant of ``variants`` (default: all in the SSP, passive, PID
    and DMPC first) with EMC ``'on'``, ``'off'`` or ``'both'``.

    ``overrides`` are ``--set`` strings (see :func:`overrides_per_variant`); ``options`` go to
    :func:`orchestrator.study.scenario_run.run` (``stop_time``, ``step_size``, ``algorithm``, ...).
    ``progress(label)`` returns the progress callback of the run called ``label`` (or ``None``);
    ``note(text)`` receives what the report should say beside the numbers; ``recordings``, a
    dict, receives each run's recording under its label. Variants may be named by their SSD's
    own name (``Dmpc``). Returns the report: ``{"scenario", "baseline", "runs": [{"variant",
    "label", "emc", "status", "metrics", "change_pct", "window", "window_note", "wall_s",
    "steps", "provenance", "error"}], "units", "status"}`` (``label``: the controller, e.g.
    ``DMPC``)."""
    from orchestrator.core.ssp.read import open_ssp, resolve_variant
    from orchestrator.core.ssp.read import variants as list_variants
    from orchestrator.study.scenario_run import default_ssp, run
    from orchestrator.study.variants import in_paper_order

    if emc not in EMC_CHOICES:
        raise UserError(f"emc {emc!r}: choose one of {', '.join(EMC_CHOICES)}")
    ssp = default_ssp() if ssp is None else ssp
    archive, _ = open_ssp(ssp)
    with archive:
        wanted = list(dict.fromkeys(resolve_variant(archive, v) for v in variants)) if variants else None
        wanted = wanted or in_paper_order(list_variants(archive))
    per_variant = overrides_per_variant(ssp, wanted, list(overrides), note)
    results = []
    for v in wanted:
        for on in EMC_CHOICES[emc]:
            label = f"{v} EMC {'on' if on else 'off'}"
            bar = progress(label) if progress is not None else None
            try:
                r = run(
                    ssp,
                    variant=v,
                    scenario=scenario,
                    emc=on,
                    overrides=per_variant[v],
                    progress=bar,
                    **options,
                )
            finally:
                if bar is not None and hasattr(bar, "close"):
                    bar.close()
            if r.window_note and note is not None:
                note(f"{label}: {r.window_note}")
            results.append(r)
    labels = run_labels(results)
    if recordings is not None:
        for r, label in zip(results, run_labels(results, len(EMC_CHOICES[emc]) > 1), strict=True):
            recordings[label] = r.recording
    base = next((r for r in results if r.variant == "Passive" and r.emc and r.status == "ok"), None)
    base = base or next((r for r in results if r.status == "ok"), None)
    rows = []
    for r, label in zip(results, labels, strict=True):
        row = {
            "variant": r.variant,
            "label": label,
            "emc": r.emc,
            "status": r.status,
            "metrics": r.metrics,
            "window": r.window,
            "window_note": r.window_note,
            "wall_s": round(r.wall_s, 6),
            "steps": r.steps,
            "provenance": r.provenance,
        }
        if base is not None and r.status == "ok":
            row["change_pct"] = percent_change(r.metrics, base.metrics)
        if r.error:
            row["error"] = r.error
        rows.append(row)
    keys = next(([k for k in r.metrics if k != "corners"] for r in results if r.metrics), [])
    return {
        "scenario": scenario,
        "baseline": {"variant": base.variant, "label": labels[results.index(base)], "emc": base.emc}
        if base
        else None,
        "runs": rows,
        "units": {k: METRIC_UNITS.get(k, "") for k in keys},
        "status": "ok" if all(r.status == "ok" for r in results) else "failed",
    }
