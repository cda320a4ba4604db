"""iwm-cosim orchestrator: an fmpy-based master algorithm for SSP-wired FMUs, and the paper's
study on it.

Two layers (docs/design.md, "The code's layers"): :mod:`orchestrator.core`, the generic FMI/SSP
co-simulation (it names no part of our car), and :mod:`orchestrator.study`, the paper's study on
top. The small public API below is loaded on first use, so that importing the core alone loads
nothing of the study or of ``fmus``.
"""

from __future__ import annotations

import importlib

__all__ = [
    "Execution",
    "HoldInputs",
    "NoEmc",
    "Observer",
    "RunResult",
    "RunSpec",
    "ScenarioRun",
    "SetValues",
    "SimulationError",
    "SspArchive",
    "SspError",
    "UserError",
    "compare",
    "compute_metrics",
    "list_scenarios",
    "percent_change",
    "read_recording",
    "read_system",
    "run",
    "simulate",
    "sweep",
    "validate_ssp",
    "variants",
    "write_csv",
    "write_parquet",
]

_HOME = {
    "orchestrator.core.errors": ("SimulationError", "SspError", "UserError"),
    "orchestrator.core.execution": ("Execution",),
    "orchestrator.core.manipulator": ("HoldInputs", "SetValues"),
    "orchestrator.core.observer": ("Observer", "read_recording", "write_csv", "write_parquet"),
    "orchestrator.core.simulation": ("RunResult", "RunSpec", "simulate"),
    "orchestrator.core.ssp.parameter_sets": ("list_scenarios",),
    "orchestrator.core.ssp.read": ("SspArchive", "read_system", "validate_ssp", "variants"),
    "orchestrator.study.compare": ("compare",),
    "orchestrator.study.coupling": ("NoEmc",),
    "orchestrator.study.metrics": ("compute_metrics", "percent_change"),
    "orchestrator.study.scenario_run": ("ScenarioRun", "run", "sweep"),
}
_WHERE = {name: module for module, names in _HOME.items() for name in names}


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'orchestrator' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
