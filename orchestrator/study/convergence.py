"""The co-simulation's own error: runs at several macro steps, couplings and master algorithms
against the monolithic reference (:mod:`fmus.models.reference`), which integrates the same model objects
together at a small step with the UEF evaluated inside every Runge–Kutta stage.

The reference is built from the parameters each component of the SSP system gets (bindings,
scenario, ``--set``), so it is the same car; it records under the orchestrator's column names and
its metrics come from :func:`orchestrator.study.metrics.compute_metrics`, as the co-simulation's do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from orchestrator.core import interrupts
from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.errors import SimulationError, UserError
from orchestrator.core.execution import Execution
from orchestrator.core.provenance import provenance
from orchestrator.study import metrics as met
from orchestrator.study.scenario_run import default_ssp, prepared, run

__all__ = [
    "REFERENCE_STEP",
    "reference_run",
    "convergence",
    "relative_errors",
    "worst_corner",
    "controller_model",
]

REFERENCE_STEP = 1e-4  # s: the reference agrees with itself at half this step to ~1e-5


def controller_model(model_name: str, parameters: dict):
    """The model object of a controller FMU (by its model name) for the reference."""
    if model_name == "DmpcController":
        from fmus.models.dmpc import controller_from_parameters
    elif model_name == "PidController":
        from fmus.models.pid import controller_from_parameters
    else:
        raise UserError(f"the monolithic reference has no model of controller FMU {model_name!r}")
    return controller_from_parameters(parameters)


def reference_run(
    ssp: str | Path | None = None,
    *,
    variant: str | None = None,
    scenario: str | None = None,
    overrides: list[str] = (),
    stop_time: float | None = None,
    emc: bool = True,
    step: float = REFERENCE_STEP,
    interval: float = 1e-3,
    progress: Callable[[int, int, float], None] | None = None,
) -> dict:
    """Run the monolithic reference of an SSP system. Returns ``{"recording": DataFrame (units in
    ``attrs``), "metrics": ..., "window": ..., "wall_s": ..., "steps": ...}``."""
    from fmus.models.reference import reference_from_parameters

    with prepared(
        ssp, variant=variant, scenario=scenario, overrides=overrides, stop_time=stop_time, emc=emc
    ) as prep:
        prep.require_window("monolithic reference")
        ex, scen = prep.execution, prep.scenario
        params = {name: ex.parameter_values(name) for name in ex.fmus}
        controller = None
        if "controller" in ex.fmus:
            controller = controller_model(ex.fmus["controller"].model_name, params["controller"])
        try:
            ref = reference_from_parameters(params, controller=controller, emc=emc, step=step)
        except (KeyError, ValueError, TypeError) as exc:
            raise UserError(f"{prep.system.label}: cannot build the monolithic reference: {exc}") from None
        start = time.perf_counter()
        interrupts.check()
        try:
            with interrupts.immediate():  # plain Python, no FMU: a signal may raise anywhere in it
                rec = ref.run(prep.stop_time, record_interval=interval, progress=progress)
        except (FloatingPointError, ValueError) as exc:
            raise SimulationError(f"monolithic reference failed: {exc}") from None
        wall = time.perf_counter() - start
        df = pd.DataFrame(rec.signals, index=pd.Index(rec.time, name="time"))
        units = {}
        for col in df.columns:
            comp, _, name = col.partition(".")
            var = ex.fmus[comp].variables.get(name) if comp in ex.fmus else None
            units[col] = var.unit if var is not None and var.unit else ""
        df.attrs["units"] = units
        window, note = met.analysis_window(df, scen.analysis_window() if scen is not None else None)
        if window is None:
            raise UserError(f"{prep.system.label}: monolithic reference: {note}")
        metrics = met.compute_metrics(df, window, fishhook=scen is not None and scen.kind == "fishhook")
        return {
            "recording": df,
            "metrics": metrics,
            "window": window,
            "wall_s": wall,
            "steps": rec.wall_steps,
        }


def relative_errors(metrics: dict, reference: dict) -> dict:
    """``(cosim − ref)/ref`` per metric (and per corner), ``None`` where the reference is 0."""
    out = {}
    for key, value in metrics.items():
        if key not in reference:
            continue
        if isinstance(value, dict):
            out[key] = relative_errors(value, reference[key])
        else:
            ref = reference[key]
            out[key] = (value - ref) / ref if ref and math.isfinite(ref) else None
    return out


def worst_corner(err: dict) -> float:
    """The largest |relative error| of any corner's own metric in ``err`` (0 if none)."""
    values = [abs(v) for c in err.get("corners", {}).values() for v in c.values() if v is not None]
    return max(values, default=0.0)


def _check_steps(steps: list[float], reference_step: float, duration: float) -> None:
    """Steps that cannot end well, refused before anything runs (a :class:`UserError`): a step too small for
    the run (more than :attr:`Execution.MAX_STEPS <orchestrator.core.execution.Execution.MAX_STEPS>` steps,
    which would run until killed), a co-simulation step that does not divide the recording interval (the
    largest step), a reference step that does not divide it either."""
    interval = steps[0]
    options = [("--reference-step", reference_step)] + [("--steps", h) for h in steps]
    for option, h in options:
        if not (math.isfinite(h) and h > 0):
            raise UserError(f"{option} {h!r}: a step must be a positive number of seconds")
        n = duration / h
        if n > Execution.MAX_STEPS:
            raise UserError(
                f"{option} {h!r} s: {n:.3g} steps over the {duration:g} s run, more than "
                f"{Execution.MAX_STEPS:.0e}"
            )
        k = interval / h
        if abs(k - round(k)) > 1e-9 * max(1.0, k):
            raise UserError(
                f"{option} {h!r} s does not divide the recording interval {interval!r} s (the largest "
                "of --steps), at which every run's metrics are sampled"
            )


def convergence(
    ssp: str | Path | None = None,
    *,
    variant: str | None = None,
    scenario: str | None = None,
    overrides: list[str] = (),
    stop_time: float | None = None,
    default_step: float | None = None,
    steps: list[float] | None = None,
    couplings: tuple[str, ...] = ("jacobian", "zoh"),
    algorithms: tuple[str, ...] = tuple(ALGORITHMS),
    reference_step: float = REFERENCE_STEP,
    log: Callable[[str], None] | None = None,
    progress: Callable[[str], Callable[[int, int, float], None]] | None = None,
) -> dict:
    """The convergence study: co-simulation at ``steps`` (default H, H/2, H/4 with H the system's default
    macro step) for each master algorithm (default every one of
    :data:`orchestrator.core.algorithm.ALGORITHMS`) and coupling, and the monolithic reference. Returns the
    JSON of docs/design.md: ``{"default_step", "reference", "runs": [{"step", "coupling", "algorithm",
    "metrics", "rel_err"}]}`` plus wall times. The recording interval is the largest step, so every run's
    metrics use the same sample times. ``progress(label)``, if given, returns the progress callback ``(step,
    steps, t)`` of the run called ``label``."""
    ssp = default_ssp() if ssp is None else ssp
    unknown = [a for a in algorithms if a not in ALGORITHMS]
    if unknown or not algorithms:
        raise UserError(f"unknown algorithm(s) {unknown}; choose from {', '.join(ALGORITHMS)}")
    say = log or (lambda _msg: None)
    bar = progress or (lambda _label: None)
    with prepared(ssp, variant=variant, scenario=scenario, overrides=overrides, stop_time=stop_time) as prep:
        prep.require_window("convergence")
        h_default = float(default_step if default_step is not None else prep.execution.step_size)
        stop, start = prep.stop_time, prep.execution.start_time
        label = prep.variant
        record = provenance(prep.spec, prep, step_size=prep.execution.step_size)
        controller = record.get("controller") or label
    steps = sorted(steps or [h_default, h_default / 2, h_default / 4], reverse=True)
    interval = steps[0]
    _check_steps(steps, reference_step, stop - start)
    common = dict(variant=variant, scenario=scenario, overrides=overrides, stop_time=stop)
    what = scenario or "default scenario"
    say(f"convergence: {controller} ({label}), {what}, {stop:g} s; reference at {reference_step:g} s")
    ref = reference_run(ssp, step=reference_step, interval=interval, progress=bar("reference"), **common)
    say(f"  reference: {ref['wall_s']:.1f} s wall")
    runs = []
    for algorithm in algorithms:
        for coupling in couplings:
            for h in steps:
                res = run(
                    ssp,
                    step_size=h,
                    coupling=coupling,
                    algorithm=algorithm,
                    interval=interval,
                    progress=bar(f"{algorithm} {coupling} H = {h * 1e3:g} ms"),
                    **common,
                )
                res.raise_for_status()
                err = relative_errors(res.metrics, ref["metrics"])
                pooled = {k: abs(v) for k, v in err.items() if k != "corners" and v is not None}
                worst_key = max(pooled, key=pooled.get, default=None)
                worst = pooled.get(worst_key, 0.0)
                of = f" of {met.METRICS[worst_key].label}" if worst_key in met.METRICS else ""
                say(
                    f"  {algorithm:14s} {coupling:8s} H = {h * 1e3:g} ms: largest relative error "
                    f"{100 * worst:.3f} %{of} ({res.wall_s:.1f} s wall)"
                )
                runs.append(
                    {
                        "step": h,
                        "coupling": coupling,
                        "algorithm": algorithm,
                        "metrics": res.metrics,
                        "rel_err": err,
                        "max_abs_rel_err": worst,
                        "max_abs_rel_err_metric": worst_key,
                        "max_abs_rel_err_corner": worst_corner(err),
                        "wall_s": res.wall_s,
                    }
                )
    return {
        "default_step": h_default,
        "scenario": scenario,
        "variant": label,
        "controller": controller,
        "provenance": record,
        "stop_time": stop,
        "reference_step": reference_step,
        "reference": ref["metrics"],
        "reference_wall_s": ref["wall_s"],
        "runs": runs,
    }
