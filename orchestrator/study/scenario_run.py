"""The paper study's runs: :class:`ScenarioRun`, what one run of a scenario of one SSP variant
is, and :func:`run`, the Python API (``iwm-cosim run`` makes the same).

A :class:`ScenarioRun` is a :class:`~orchestrator.core.simulation.RunSpec` that knows the
vehicle: its scenario parameters (the stop time and RMS window), the EMC switch and the UEF
coupling, the default recording and the six metrics (:mod:`orchestrator.study.metrics`).
:func:`orchestrator.core.simulation.simulate` runs it. A failed simulation does not raise: the
result has ``status == 'failed'``, the message, and what was recorded until the failure.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from orchestrator.core import simulation
from orchestrator.core.errors import UserError
from orchestrator.core.execution import Execution
from orchestrator.core.simulation import RunResult, RunSpec
from orchestrator.study import metrics as met
from orchestrator.study.coupling import NoEmc, ZohCoupling, warn_coupling
from orchestrator.study.scenarios import SCENARIO_COMPONENT, vehicle_scenario
from orchestrator.study.variants import components_of, controller_label

if TYPE_CHECKING:  # pandas costs 0.4 s to import: only where a DataFrame is made or read
    import pandas as pd

__all__ = ["DEFAULT_SSP", "SSP_ENV", "default_ssp", "COUPLINGS", "ScenarioRun", "prepared", "run", "sweep"]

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


COUPLINGS = ("jacobian", "zoh")


@dataclass(frozen=True)
class ScenarioRun(RunSpec):
    """One scenario of one SSP variant (the fields of :class:`RunSpec`, and):

    Args:
        ssp: as :class:`RunSpec`; default :func:`default_ssp`.
        scenario: scenario name (``resources/scenarios/<name>.ssv``), applied to ``vehicle``.
        signals: default :func:`orchestrator.study.metrics.default_signals`.
        emc: ``False`` feeds the UEF back as zero (:class:`~orchestrator.study.coupling.NoEmc`).
        coupling: ``'jacobian'`` (the UEF stiffness is used inside the vehicle's step) or
            ``'zoh'`` (``k_uef`` held at 0: a plain zero-order hold of the UEF).
    """

    emc: bool = True
    coupling: str = "jacobian"

    scenario_component: ClassVar[str] = SCENARIO_COMPONENT
    sweep_axes: ClassVar[tuple[str, ...]] = ("emc", "scenario")
    metric_units: ClassVar[dict[str, str]] = met.METRIC_UNITS

    def __post_init__(self):
        super().__post_init__()
        if not isinstance(self.emc, bool):
            raise UserError(f"emc: expected true or false, got {self.emc!r}")
        if self.coupling not in COUPLINGS:
            raise UserError(f"unknown coupling {self.coupling!r}; choose one of {', '.join(COUPLINGS)}")

    def default_ssp(self) -> Path:
        return default_ssp()

    def configure(self, execution: Execution) -> None:
        if not self.emc:
            NoEmc().apply(execution)
        if self.coupling == "zoh":
            ZohCoupling().apply(execution)
        warn_coupling(execution)

    def scenario_of(self, execution: Execution):
        if SCENARIO_COMPONENT not in execution.fmus:
            return None
        return vehicle_scenario(execution.parameter_values(SCENARIO_COMPONENT))

    def check(self, execution: Execution, scenario, stop_time: float) -> None:
        if scenario is not None:
            _check_road(execution, scenario, stop_time)

    def default_signals(self, execution: Execution) -> list[str]:
        return met.default_signals(execution)

    def metrics(self, recording: pd.DataFrame, window: tuple[float, float], scenario) -> dict:
        fishhook = scenario is not None and scenario.kind == "fishhook"
        return met.compute_metrics(recording, window, fishhook=fishhook)

    def labels(self) -> dict:
        return {"emc": self.emc}

    def describe(self, execution: Execution) -> dict:
        components = components_of(execution)
        return {"controller": controller_label(components), "components": components}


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


def prepared(ssp: str | Path | None = None, **options):
    """:func:`orchestrator.core.simulation.prepared` of ``ScenarioRun(ssp, **options)``: the
    system set up for one scenario, not yet initialized (a context manager yielding a
    :class:`~orchestrator.core.simulation.Prepared`)."""
    return simulation.prepared(ScenarioRun(ssp=ssp, **options))


def run(
    ssp: str | Path | None = None,
    *,
    progress: Callable[[int, int, float], None] | None = None,
    isolated: bool = False,
    **options,
) -> RunResult:
    """Run one scenario of one SSP variant: ``ScenarioRun(ssp, **options)`` (its fields, all
    keyword arguments: ``variant``, ``scenario``, ``overrides``, ``stop_time``, ``step_size``,
    ``algorithm``, ``emc``, ``coupling``, ``signals``, ``interval``, ``multiples``, ``batched``,
    ``realtime``, ``realtime_strict``, ``stream``; an unknown one is a :class:`TypeError`) run by
    :func:`orchestrator.core.simulation.simulate`.

    Args:
        ssp: ``.ssp`` archive, folder or ``.ssd`` file (default :func:`default_ssp`).
        progress: ``progress(k, n, t)`` callback.
        isolated: run in a child process (:mod:`orchestrator.core.isolation`): the FMUs never load
            in this one, so this process survives a crash in an FMU's native code (raised as
            :class:`SimulationError`). Same result.

    Raises:
        UserError: bad input (named in the message). A failed simulation is returned instead.
        RunInterrupted: Ctrl-C or SIGTERM (a ``KeyboardInterrupt``); its ``result`` holds what
            was recorded.
    """
    spec = ScenarioRun(ssp=ssp, **options)
    if isolated:
        from orchestrator.core.isolation import run_isolated

        return run_isolated(spec.resolved(), progress)
    return simulation.simulate(spec, progress=progress)


def sweep(spec: str | Path, **options) -> list[dict]:
    """The parameter sweep of the SPEC file ``spec`` (:mod:`orchestrator.core.sweep`), each
    point a :class:`ScenarioRun`; ``options`` as :func:`orchestrator.core.sweep.sweep`
    (``scheduler``, ``workers``, ``progress``, ``out_csv``). Returns one row per run."""
    from orchestrator.core import sweep as sweeps

    return sweeps.sweep(sweeps.read_spec(spec, ScenarioRun), **options)
