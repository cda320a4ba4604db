"""One run of a scenario: :func:`run`, its :class:`RunResult`, and :func:`prepared`, the set-up
it shares with the convergence study and sweeps.

:func:`run` is the whole chain: read the SSP, build the execution, apply the scenario, overrides
and the EMC switch, record, compute the metrics. A failed simulation does not raise: the result
has ``status == 'failed'``, the message, and what was recorded until the failure.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.core.errors import RunInterrupted, SimulationError, UserError
from orchestrator.core.execution import Execution
from orchestrator.core.jsonio import jsonable
from orchestrator.core.manipulator import NoEmc, SetValues, ZohCoupling
from orchestrator.core.observer import Observer
from orchestrator.core.ssp.read import SspArchive, open_ssp, read_system
from orchestrator.study import metrics as met
from orchestrator.study.coupling import warn_coupling
from orchestrator.study.scenarios import SCENARIO_COMPONENT, scenario_binding, vehicle_scenario

if TYPE_CHECKING:  # pandas costs 0.4 s to import: only where a DataFrame is made or read
    import pandas as pd

__all__ = [
    "DEFAULT_SSP",
    "SSP_ENV",
    "default_ssp",
    "RunResult",
    "COUPLINGS",
    "Prepared",
    "prepared",
    "run",
]

DEFAULT_SSP = Path("build/ssp/IwmEv.ssp")  # where `make ssp` writes it, in the project folder
SSP_ENV = "IWM_COSIM_SSP"
PROJECT_SSP = Path(__file__).resolve().parents[2] / DEFAULT_SSP


def default_ssp() -> Path:
    """The SSP used when none is given: ``$IWM_COSIM_SSP`` if set, else ``build/ssp/IwmEv.ssp``
    in the working folder, else the one ``make ssp`` built in this project's folder (found from
    any working folder). Raises :class:`UserError` saying where it looked and how to point at one."""
    env = os.environ.get(SSP_ENV)
    if env:
        return Path(env).absolute()
    for path in (DEFAULT_SSP.absolute(), PROJECT_SSP):
        if path.exists():
            return path
    raise UserError(
        f"no SSP given, and none at {DEFAULT_SSP} here nor at {PROJECT_SSP} (run `make ssp` in the "
        f"project folder): give the SSP as an argument or set {SSP_ENV}"
    )


@dataclass
class RunResult:
    """What :func:`run` returns. ``status`` is ``'ok'`` or ``'failed'`` (then ``error`` says why
    and ``recording`` holds what was recorded until the failure); ``'interrupted'`` comes with
    :class:`~orchestrator.core.errors.RunInterrupted`, which carries the result.

    ``window`` (s) is what the metrics were computed over, ``scenario_window`` the scenario's RMS
    window, and ``window_note`` says why the two differ (a run shorter than the scenario; no
    metrics at all when it ends before the window opens), else ``None``."""

    status: str
    recording: pd.DataFrame
    metrics: dict
    window: tuple[float, float] | None
    wall_s: float
    steps: int
    stop_time: float
    step_size: float
    algorithm: str
    variant: str
    scenario: str | None
    emc: bool
    order: list[str]
    error: str | None = None
    exception: SimulationError | None = field(default=None, repr=False)
    scenario_window: tuple[float, float] | None = None
    window_note: str | None = None

    def summary(self) -> dict:
        """The JSON-ready summary (``run --json``): standard JSON types only."""
        out = {
            "metrics": self.metrics,
            "status": self.status,
            "wall_s": round(self.wall_s, 6),
            "steps": self.steps,
            "variant": self.variant,
            "scenario": self.scenario,
            "emc": self.emc,
            "algorithm": self.algorithm,
            "step_size": self.step_size,
            "stop_time": self.stop_time,
            "window": self.window,
            "scenario_window": self.scenario_window,
            "window_note": self.window_note,
            "order": self.order,
        }
        if self.error:
            out["error"] = self.error
        return jsonable(out)

    def raise_for_status(self) -> RunResult:
        if self.exception is not None:
            raise self.exception
        return self


@dataclass
class Prepared:
    """A system set up for one scenario, not yet initialized (see :func:`prepared`)."""

    archive: SspArchive
    system: object
    execution: Execution
    variant: str
    scenario: object  # fmus.models.scenario.Scenario, or None for a system without one
    stop_time: float

    def require_window(self, what: str) -> None:
        """Refuse (a :class:`UserError` naming ``what``) a run that would end before the
        scenario's RMS window opens: its metrics would not be the scenario's."""
        if self.scenario is None:
            return
        a, b = self.scenario.analysis_window()
        if self.stop_time <= a:
            raise UserError(
                f"{what}: stop time {self.stop_time:g} s ends before the scenario's RMS window "
                f"({a:g}-{b:g} s) opens, so no metric would be the scenario's; give a stop time "
                f"after {a:g} s"
            )


COUPLINGS = ("jacobian", "zoh")


@contextmanager
def prepared(
    ssp: str | Path | None = None,
    *,
    variant: str | None = None,
    scenario: str | None = None,
    overrides: list[str] = (),
    stop_time: float | None = None,
    step_size: float | None = None,
    algorithm: str = "gauss-seidel",
    emc: bool = True,
    coupling: str = "jacobian",
    multiples: dict[str, int] | None = None,
    batched: bool = True,
):
    """Read the SSP and set up an :class:`Execution` for one scenario (arguments as in
    :func:`run`): bindings, scenario, ``--set`` overrides, the EMC switch and the coupling applied,
    the stop time resolved. Yields a :class:`Prepared`; everything is closed on exit."""
    ssp = default_ssp() if ssp is None else ssp
    if coupling not in COUPLINGS:
        raise UserError(f"unknown coupling {coupling!r}; choose one of {', '.join(COUPLINGS)}")
    archive, variant = open_ssp(ssp, variant)
    with archive:
        system = read_system(archive, variant)
        with Execution(
            system, algorithm=algorithm, step_size=step_size, multiples=multiples, batched=batched
        ) as ex:
            if scenario is not None:
                if SCENARIO_COMPONENT not in ex.fmus:
                    raise UserError(
                        f"{system.label}: scenario {scenario!r} needs a {SCENARIO_COMPONENT!r} component"
                    )
                ex.add_parameters(scenario_binding(archive, scenario), SCENARIO_COMPONENT)
            SetValues(list(overrides)).apply(ex)
            if not emc:
                NoEmc().apply(ex)
            if coupling == "zoh":
                ZohCoupling().apply(ex)
            warn_coupling(ex)
            scen = (
                vehicle_scenario(ex.parameter_values(SCENARIO_COMPONENT))
                if SCENARIO_COMPONENT in ex.fmus
                else None
            )
            if stop_time is None:
                stop_time = scen.duration if scen is not None else system.stop_time
            if stop_time is None:
                raise UserError(f"{system.label}: no stop time (no DefaultExperiment stopTime); give one")
            ex.steps_for(stop_time)  # a bad stop time is a user error before anything runs
            if scen is not None:
                _check_road(ex, scen, float(stop_time))
            yield Prepared(archive, system, ex, variant, scen, float(stop_time))


def _check_road(ex: Execution, scen, stop_time: float) -> None:
    """A stop time that would drive the vehicle off the end of its road fails only when it gets
    there (maybe hours later): refused up front, from the scenario's reference speed."""
    length = ex.parameter_values(SCENARIO_COMPONENT).get("road_length")
    if not isinstance(length, float) or length <= 0:
        return
    distance = float(scen.distance(stop_time))
    if distance > length:
        raise UserError(
            f"stop time {stop_time!r} s: at the scenario's reference speed the vehicle covers "
            f"{distance:.6g} m, beyond the end of its road ({SCENARIO_COMPONENT}.road_length = "
            f"{length:g} m); give a shorter stop time or a longer road"
        )


def run(
    ssp: str | Path | None = None,
    *,
    variant: str | None = None,
    scenario: str | None = None,
    overrides: list[str] = (),
    stop_time: float | None = None,
    step_size: float | None = None,
    algorithm: str = "gauss-seidel",
    emc: bool = True,
    coupling: str = "jacobian",
    signals: list[str] | None = None,
    interval: float | None = None,
    multiples: dict[str, int] | None = None,
    progress: Callable[[int, int, float], None] | None = None,
    batched: bool = True,
    isolated: bool = False,
) -> RunResult:
    """Run one scenario of one SSP variant.

    Args:
        ssp: ``.ssp`` archive, folder or ``.ssd`` file (default :func:`default_ssp`).
        variant: SSD variant name (default ``SystemStructure``).
        scenario: scenario name (``resources/scenarios/<name>.ssv``), applied to ``vehicle``.
        overrides: ``comp.param=value`` strings (``--set``), applied last.
        stop_time: s; default the scenario's duration, else the SSD's DefaultExperiment stop.
        step_size: macro step in s (default: see :class:`~orchestrator.core.execution.Execution`).
        algorithm: ``'gauss-seidel'``, ``'jacobi'`` or ``'jacobi-ordered'``
            (:data:`orchestrator.core.algorithm.ALGORITHMS`).
        emc: ``False`` feeds the UEF back as zero (:class:`~orchestrator.core.manipulator.NoEmc`).
        coupling: ``'jacobian'`` (the UEF stiffness is used inside the vehicle's step) or
            ``'zoh'`` (``k_uef`` held at 0: a plain zero-order hold of the UEF).
        signals: what to record (default :func:`orchestrator.study.metrics.default_signals`).
        interval: recording interval in s (default the macro step).
        multiples: component -> step multiple.
        progress: ``progress(k, n, t)`` callback.
        batched: ``False`` uses per-variable get/set (benchmark only).
        isolated: run in a child process (:mod:`orchestrator.core.isolation`): the FMUs never load in
            this one, so this process survives a crash in an FMU's native code (raised as
            :class:`SimulationError`). Same result.

    Raises:
        UserError: bad input (named in the message). A failed simulation is returned instead.
        RunInterrupted: Ctrl-C or SIGTERM (a ``KeyboardInterrupt``); its ``result`` holds what
            was recorded.
    """
    ssp = default_ssp() if ssp is None else ssp
    if isolated:
        from orchestrator.core.isolation import run_isolated

        kwargs = dict(
            variant=variant,
            scenario=scenario,
            overrides=list(overrides),
            stop_time=stop_time,
            step_size=step_size,
            algorithm=algorithm,
            emc=emc,
            coupling=coupling,
            signals=signals,
            interval=interval,
            multiples=multiples,
            batched=batched,
        )
        return run_isolated(ssp, kwargs, progress)
    with prepared(
        ssp,
        variant=variant,
        scenario=scenario,
        overrides=overrides,
        stop_time=stop_time,
        step_size=step_size,
        algorithm=algorithm,
        emc=emc,
        coupling=coupling,
        multiples=multiples,
        batched=batched,
    ) as prep:
        ex, scen, stop_time = prep.execution, prep.scenario, prep.stop_time
        observer = Observer(signals, interval=interval, default=met.default_signals)
        error, exc = None, None
        start = time.perf_counter()
        phase = getattr(progress, "phase", None)
        if phase is not None:
            phase(f"starting {len(ex.system.components)} FMU instances")
        try:
            ex.run(stop_time, observer=observer, progress=progress)
            status = "ok"
        except SimulationError as e:
            status, error, exc = "failed", str(e), e
            if "KeyboardInterrupt" in error:  # Ctrl-C or SIGTERM while an FMU's Python code ran
                status = "interrupted"
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM in the master's own code
            t = ex.time if ex.time is not None else ex.start_time
            status, error = "interrupted", f"interrupted at t={t:.9g} s"
            exc = SimulationError(error, time=t)
        wall = time.perf_counter() - start
        df = observer.to_dataframe()
        scen_window = tuple(scen.analysis_window()) if scen is not None else None
        window, note = met.analysis_window(df, scen_window)
        fishhook = scen is not None and scen.kind == "fishhook"
        ok = status == "ok" and window is not None
        metrics = met.compute_metrics(df, window, fishhook=fishhook) if ok else {}
        result = RunResult(
            status=status,
            recording=df,
            metrics=metrics,
            window=window,
            wall_s=wall,
            steps=ex.steps_done,
            stop_time=float(stop_time),
            step_size=ex.step_size,
            algorithm=algorithm,
            variant=prep.variant,
            scenario=scenario,
            emc=emc,
            order=list(ex.order),
            error=error,
            exception=exc,
            scenario_window=scen_window,
            window_note=note,
        )
        if status == "interrupted":
            raise RunInterrupted(result)
        return result
