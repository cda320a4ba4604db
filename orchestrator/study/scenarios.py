"""Scenarios: the paper's driving scenarios as parameter sets of the vehicle in an SSP.

A scenario is an SSV parameter set ``resources/scenarios/<name>.ssv`` in the SSP, applied to the
``vehicle`` component after the SSD's own bindings (and before ``--set`` overrides). Its
parameters are the flat names of :func:`fmus.models.scenario.scenario_to_parameters`, so the
vehicle's parameters also tell a run the scenario's duration (the default stop time) and
analysis window (the metrics' RMS window). Runs themselves: :mod:`orchestrator.study.scenario_run`.
"""

from __future__ import annotations

from orchestrator.core.errors import UserError
from orchestrator.core.ssp.parameter_sets import list_scenarios, scenario_binding

__all__ = ["SCENARIO_COMPONENT", "describe_scenarios", "paper_order", "vehicle_scenario"]

SCENARIO_COMPONENT = "vehicle"


def vehicle_scenario(parameters: dict):
    """The :class:`fmus.models.scenario.Scenario` described by a vehicle's parameters, or
    ``None`` when they are not a scenario (a fixture system, missing keys)."""
    try:
        from fmus.models.scenario import PAPER_SCENARIOS, scenario_from_parameters, scenario_to_parameters
    except ImportError:
        return None
    keys = scenario_to_parameters(next(iter(PAPER_SCENARIOS.values())))
    if not set(keys) <= set(parameters):
        return None
    try:
        return scenario_from_parameters({k: parameters[k] for k in keys})
    except ValueError as exc:
        raise UserError(f"{SCENARIO_COMPONENT}: the scenario parameters are inconsistent: {exc}") from None


def paper_order(names: list[str]) -> list[str]:
    """``names`` in the paper's order (constant speeds, acceleration, deceleration phases, the
    fishhook), any other after them in the order given."""
    try:
        from fmus.models.scenario import PAPER_SCENARIOS
    except ImportError:
        return list(names)
    rank = {n: i for i, n in enumerate(PAPER_SCENARIOS)}
    return sorted(names, key=lambda n: rank.get(n, len(rank)))


def describe_scenarios(ssp) -> list[dict]:
    """Every scenario of the SSP at ``ssp``: ``name``, ``file`` and, for a vehicle scenario,
    ``kind``, ``v_start``, ``v_end`` (m/s), ``duration`` (s) and the RMS ``window`` (s)."""
    from orchestrator.core.ssp.read import open_ssp

    archive, _ = open_ssp(ssp)
    rows = []
    with archive:
        for name in paper_order(list_scenarios(archive)):
            binding = scenario_binding(archive, name)
            row = {"name": name, "file": binding.origin}
            try:
                s = vehicle_scenario({p.name: p.value for p in binding.parameters})
            except UserError:
                s = None
            if s is not None:
                row.update(
                    kind=s.kind,
                    v_start=s.v_start,
                    v_end=s.v_end,
                    duration=s.duration,
                    window=list(s.analysis_window()),
                )
            rows.append(row)
    return rows
