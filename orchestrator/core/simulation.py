"""One run of an SSP: what to run (:class:`RunSpec`), the system set up for it (:func:`prepared`),
and the run itself (:func:`simulate`), which returns a :class:`RunResult`.

A :class:`RunSpec` is the one place a run's options are spelled out and checked: the command
line, the Python API, a sweep's points and an isolated run's child all build one. A study
(``orchestrator.study``) subclasses it to add what its runs mean: options of its own, what its
scenario is, which signals to record, the metrics. This module names no study: the hooks below
do nothing here.

A failed simulation does not raise: the result has ``status == 'failed'``, the message, and what
was recorded until the failure.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.errors import RunInterrupted, SimulationError, UserError
from orchestrator.core.execution import Execution
from orchestrator.core.jsonio import jsonable
from orchestrator.core.manipulator import SetValues, parse_assignment
from orchestrator.core.observer import Observer, analysis_window
from orchestrator.core.provenance import provenance
from orchestrator.core.realtime import Pacer, check_factor
from orchestrator.core.ssp.parameter_sets import scenario_binding
from orchestrator.core.ssp.read import SspArchive, open_ssp, read_system
from orchestrator.core.stream import UdpStream, parse_url

if TYPE_CHECKING:  # pandas costs 0.4 s to import: only where a DataFrame is made or read
    import pandas as pd

__all__ = ["RunSpec", "Prepared", "prepared", "RunResult", "simulate"]


@dataclass(frozen=True)
class RunSpec:
    """What one run is. Every field is checked when the spec is made (a :class:`UserError`
    naming the field); what needs the system (a component, a parameter, a step that fits) is
    checked by :func:`prepared`.

    Args:
        ssp: ``.ssp`` archive, folder or ``.ssd`` file (``None``: :meth:`default_ssp`).
        variant: SSD variant name (default ``SystemStructure``).
        scenario: parameter set ``resources/scenarios/<name>.ssv``, applied to
            :attr:`scenario_component`.
        overrides: ``comp.param=value`` strings (``--set``), applied after the scenario.
        stop_time: s; default the scenario's duration, else the SSD's DefaultExperiment stop.
        step_size: macro step in s (default: see :class:`~orchestrator.core.execution.Execution`).
        algorithm: a name of :data:`orchestrator.core.algorithm.ALGORITHMS`.
        signals: ``instance.variable`` names to record (default :meth:`default_signals`).
        interval: recording interval in s (default the macro step).
        multiples: component -> step multiple (kept as sorted ``(component, multiple)`` pairs).
        batched: ``False`` uses per-variable get/set (benchmark only).
        realtime: pace the run at this many simulated seconds per wall-clock second (1: the
            wall clock; :class:`~orchestrator.core.realtime.Pacer`); ``None`` runs flat out.
        realtime_strict: a step that ends after its wall-clock deadline fails the run (only
            with ``realtime``).
        stream: ``udp://HOST:PORT``: send every recorded sample there as it is taken
            (:mod:`orchestrator.core.stream`).

    Pacing and streaming change no number of a run: its recording and metrics are the same with
    them or without (``realtime_strict`` may stop it early, as a failed simulation).
    """

    ssp: str | Path | None = None
    variant: str | None = None
    scenario: str | None = None
    overrides: tuple[str, ...] = ()
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str = "gauss-seidel"
    signals: tuple[str, ...] | None = None
    interval: float | None = None
    multiples: Mapping[str, int] | tuple[tuple[str, int], ...] | None = None
    batched: bool = True
    realtime: float | None = None
    realtime_strict: bool = False
    stream: str | None = None

    scenario_component: ClassVar[str | None] = None  # the component a scenario's parameters set
    sweep_axes: ClassVar[tuple[str, ...]] = ("scenario",)  # fields a sweep may list, outermost first
    metric_units: ClassVar[Mapping[str, str]] = {}  # the metrics :meth:`evaluate` gives, with units

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        if self.ssp is not None and not isinstance(self.ssp, str | Path):
            raise UserError(f"ssp: expected a path, got {self.ssp!r}")
        for name in ("variant", "scenario"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, str):
                raise UserError(f"{name}: expected a name, got {value!r}")
        if isinstance(self.overrides, str) or not all(isinstance(o, str) for o in self.overrides):
            raise UserError(f"overrides: expected a list of 'comp.param=value', got {self.overrides!r}")
        put("overrides", tuple(self.overrides))
        for text in self.overrides:
            parse_assignment(text)
        for name in ("stop_time", "step_size", "interval"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise UserError(f"{name}: expected a number of seconds, got {value!r}")
        if self.algorithm not in ALGORITHMS:
            raise UserError(f"unknown algorithm {self.algorithm!r}; choose one of {', '.join(ALGORITHMS)}")
        if self.signals is not None:
            if isinstance(self.signals, str) or not all(isinstance(s, str) for s in self.signals):
                raise UserError(f"signals: expected a list of 'instance.variable', got {self.signals!r}")
            put("signals", tuple(self.signals))
        if self.multiples is not None:  # pairs, so that the spec stays hashable and immutable
            put("multiples", tuple(sorted(dict(self.multiples).items())))
        if not isinstance(self.batched, bool):
            raise UserError(f"batched: expected true or false, got {self.batched!r}")
        if self.realtime is not None:
            put("realtime", check_factor(self.realtime))
        if not isinstance(self.realtime_strict, bool):
            raise UserError(f"realtime_strict: expected true or false, got {self.realtime_strict!r}")
        if self.realtime_strict and self.realtime is None:
            raise UserError("realtime_strict (--realtime-strict) needs realtime (--realtime FACTOR)")
        if self.stream is not None:
            parse_url(self.stream)

    def replace(self, **changes) -> RunSpec:
        """A copy with ``changes`` (checked again); an unknown field is a :class:`TypeError`."""
        return dataclasses.replace(self, **changes)

    def resolved(self) -> RunSpec:
        """This spec with its SSP named (:meth:`default_ssp` when ``ssp`` is ``None``)."""
        return self if self.ssp is not None else self.replace(ssp=self.default_ssp())

    # -- what a study adds (these do nothing here) ---------------------------------------------
    def default_ssp(self) -> str | Path:
        """The SSP when none is given."""
        raise UserError("no SSP given: give the SSP archive, folder or .ssd")

    def configure(self, execution: Execution) -> None:
        """Set up ``execution`` further, after the scenario and the overrides."""

    def scenario_of(self, execution: Execution):
        """What the scenario is, from the configured parameters: an object with ``duration``
        (s) and ``analysis_window()`` (s, s), or ``None``."""
        return None

    def check(self, execution: Execution, scenario, stop_time: float) -> None:
        """Refuse a run that cannot end well, before it starts (a :class:`UserError`)."""

    def default_signals(self, execution: Execution) -> list[str] | None:
        """What to record when :attr:`signals` is ``None`` (``None``: every Real output)."""
        return None

    def window(self, recording: pd.DataFrame, scenario) -> tuple[tuple[float, float] | None, str | None]:
        """``(window, note)``: the span of ``recording`` (s) the metrics are computed over, and
        why it is not the scenario's (``None`` if it is): :func:`analysis_window`."""
        return analysis_window(recording, tuple(scenario.analysis_window()) if scenario is not None else None)

    def metrics(self, recording: pd.DataFrame, window: tuple[float, float], scenario) -> dict:
        """The metrics of a finished run's ``recording`` over ``window``."""
        return {}

    def labels(self) -> dict:
        """What a result's summary says of this spec beyond the core's fields."""
        return {}

    def describe(self, execution: Execution) -> dict:
        """What a result's provenance says of the system beyond its variant (e.g. what its
        components are), JSON-ready."""
        return {}


@dataclass
class Prepared:
    """A system set up for one run, not yet initialized (see :func:`prepared`)."""

    archive: SspArchive
    system: object
    execution: Execution
    variant: str
    scenario: object  # RunSpec.scenario_of's answer, or None
    stop_time: float
    spec: RunSpec | None = None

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


@contextmanager
def prepared(spec: RunSpec, *, origin: str = "--set"):
    """Read the SSP and set up an :class:`Execution` for ``spec``: bindings, scenario,
    overrides and :meth:`RunSpec.configure` applied, the stop time resolved and checked. Yields
    a :class:`Prepared`; everything is closed on exit. ``origin`` names where the overrides come
    from in errors."""
    archive, variant = open_ssp(spec.resolved().ssp, spec.variant)
    with archive:
        system = read_system(archive, variant)
        variant = system.variant  # the file, when the variant was named by its SSD's own name
        with Execution(
            system,
            algorithm=spec.algorithm,
            step_size=spec.step_size,
            multiples=dict(spec.multiples) if spec.multiples is not None else None,
            batched=spec.batched,
        ) as ex:
            comp = spec.scenario_component
            if spec.scenario is not None:
                if comp is None or comp not in ex.fmus:
                    raise UserError(f"{system.label}: scenario {spec.scenario!r} needs a {comp!r} component")
                ex.add_parameters(scenario_binding(archive, spec.scenario), comp)
            SetValues(list(spec.overrides), origin=origin).apply(ex)
            spec.configure(ex)
            scen = spec.scenario_of(ex)
            stop_time = spec.stop_time
            if stop_time is None:
                stop_time = scen.duration if scen is not None else system.stop_time
            if stop_time is None:
                raise UserError(f"{system.label}: no stop time (no DefaultExperiment stopTime); give one")
            ex.steps_for(stop_time)  # a bad stop time is a user error before anything runs
            spec.check(ex, scen, float(stop_time))
            yield Prepared(archive, system, ex, variant, scen, float(stop_time), spec)


@dataclass
class RunResult:
    """What :func:`simulate` returns. ``status`` is ``'ok'`` or ``'failed'`` (then ``error``
    says why and ``recording`` holds what was recorded until the failure); ``'interrupted'``
    comes with :class:`~orchestrator.core.errors.RunInterrupted`, which carries the result.

    ``window`` (s) is what the metrics were computed over, ``scenario_window`` the scenario's RMS
    window, and ``window_note`` says why the two differ (a run shorter than the scenario; no
    metrics at all when it ends before the window opens), else ``None``. The spec's fields are
    the result's attributes too (``result.overrides``, and a study's own, e.g. ``result.emc``),
    but for ``realtime`` and ``stream``, which are what the pacing and the stream did
    (:meth:`~orchestrator.core.realtime.Pacer.stats`,
    :meth:`~orchestrator.core.stream.UdpStream.stats`; ``None`` when not used): the spec's
    own are ``result.spec.realtime`` and ``result.spec.stream``."""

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
    order: list[str]
    spec: RunSpec = field(default_factory=RunSpec, repr=False)
    error: str | None = None
    exception: SimulationError | None = field(default=None, repr=False)
    scenario_window: tuple[float, float] | None = None
    window_note: str | None = None
    provenance: dict = field(default_factory=dict)  # :func:`orchestrator.core.provenance.provenance`
    realtime: dict | None = None  # Pacer.stats() of a paced run
    stream: dict | None = None  # UdpStream.stats() of a streamed run

    def __getattr__(self, name: str):
        spec = self.__dict__.get("spec")  # absent while unpickling
        if spec is None or name.startswith("_") or not hasattr(spec, name):
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return getattr(spec, name)

    def summary(self) -> dict:
        """The JSON-ready summary (``run --json``): standard JSON types only."""
        out = {
            "metrics": self.metrics,
            "status": self.status,
            "wall_s": round(self.wall_s, 6),
            "steps": self.steps,
            "variant": self.variant,
            "scenario": self.scenario,
            **self.spec.labels(),
            "algorithm": self.algorithm,
            "step_size": self.step_size,
            "stop_time": self.stop_time,
            "window": self.window,
            "scenario_window": self.scenario_window,
            "window_note": self.window_note,
            "order": self.order,
            "realtime": self.realtime,
            "stream": self.stream,
            "provenance": self.provenance,
        }
        if self.error:
            out["error"] = self.error
        return jsonable(out)

    def raise_for_status(self) -> RunResult:
        if self.exception is not None:
            raise self.exception
        return self


def simulate(spec: RunSpec, *, progress: Callable[[int, int, float], None] | None = None) -> RunResult:
    """Run ``spec`` in this process: set up (:func:`prepared`), run and record (an
    :class:`~orchestrator.core.observer.Observer`), then :meth:`RunSpec.window` and
    :meth:`RunSpec.metrics`. (In a child process: :func:`orchestrator.core.isolation.run_isolated`.)

    Args:
        spec: the run.
        progress: ``progress(k, n, t)`` callback (its ``phase(text)``, if any, hears the phases).

    Raises:
        UserError: bad input (named in the message). A failed simulation is returned instead.
        RunInterrupted: Ctrl-C or SIGTERM (a ``KeyboardInterrupt``); its ``result`` holds what
            was recorded.
    """
    spec = spec.resolved()
    # the stream's socket opens (its host resolved) before any FMU is instantiated (prepared()
    # only reads and checks), and is closed whatever happens
    with (
        prepared(spec) as prep,
        UdpStream(spec.stream) if spec.stream is not None else nullcontext() as stream,
    ):
        ex, scen, stop_time = prep.execution, prep.scenario, prep.stop_time
        observer = Observer(
            list(spec.signals) if spec.signals is not None else None,
            interval=spec.interval,
            default=spec.default_signals,
            sinks=[stream] if stream is not None else (),
        )
        pacer = Pacer(spec.realtime, spec.realtime_strict) if spec.realtime is not None else None
        record = provenance(spec, prep, step_size=ex.step_size)
        error, exc = None, None
        start = time.perf_counter()
        phase = getattr(progress, "phase", None)
        if phase is not None:
            phase(f"starting {len(ex.system.components)} FMU instances")
        try:
            ex.run(stop_time, observer=observer, progress=progress, pacer=pacer)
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
        window, note = spec.window(df, scen)
        metrics = spec.metrics(df, window, scen) if status == "ok" and window is not None else {}
        result = RunResult(
            status=status,
            recording=df,
            metrics=metrics,
            window=window,
            wall_s=wall,
            steps=ex.steps_done,
            stop_time=float(stop_time),
            step_size=ex.step_size,
            algorithm=spec.algorithm,
            variant=prep.variant,
            scenario=spec.scenario,
            order=list(ex.order),
            spec=spec,
            error=error,
            exception=exc,
            scenario_window=tuple(scen.analysis_window()) if scen is not None else None,
            window_note=note,
            provenance=record,
            realtime=pacer.stats() if pacer is not None else None,
            stream=stream.stats() if stream is not None else None,
        )
        if status == "interrupted":
            raise RunInterrupted(result)
        return result
