"""The paper's coupled system as one FMU (``iwm-cosim container``, ``make container``): the
DMPC variant in scenario ``const_20`` by default, built by
:func:`orchestrator.core.container.build_container` under the name ``IwmEvSystem``, exposing
every output of ``vehicle`` and of each ``uef_<c>`` and the controller's ``f_act_<c>``."""

from __future__ import annotations

from pathlib import Path

from orchestrator.core import container
from orchestrator.core.container import ContainerInfo
from orchestrator.study.scenario_run import ScenarioRun

__all__ = ["CONTAINER_NAME", "DEFAULT_SCENARIO", "exposed_outputs", "build", "build_container"]

CONTAINER_NAME = "IwmEvSystem"  # modelIdentifier, and the FMU's file name in build/fmus
DEFAULT_SCENARIO = "const_20"


def exposed_outputs(component: str, model_variables) -> list[str]:
    """The variables of ``component`` the container exposes: every output of the vehicle and of a
    UEF, the controller's ``f_act_*`` forces, nothing of the drives."""
    outputs = [v.name for v in model_variables if v.causality == "output"]
    if component == "vehicle" or component.startswith("uef_"):
        return outputs
    if component == "controller":
        return [n for n in outputs if n.startswith("f_act_")]
    return []


def build(spec: ScenarioRun, out: str | Path) -> ContainerInfo:
    """The system FMU of the run ``spec`` at ``out`` (a ``.fmu`` path): ``spec.step_size`` is
    its internal step, ``spec.stop_time`` its default stop time (default the scenario's
    duration); an importer may run it longer, up to the end of the road."""
    return container.build_container(spec, out=out, name=CONTAINER_NAME, exposed=exposed_outputs)


def build_container(
    ssp: str | Path | None = None, *, out: str | Path, scenario: str | None = DEFAULT_SCENARIO, **options
) -> ContainerInfo:
    """:func:`build` of ``ScenarioRun(ssp, scenario=scenario, **options)``: ``scenario`` ``None``
    takes the SSD's bindings only."""
    return build(ScenarioRun(ssp=ssp, scenario=scenario, **options), out)
