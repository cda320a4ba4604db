"""An SSP's named parameter sets: ``resources/scenarios/<name>.ssv``, each applied to one
component after the SSD's own bindings and before ``--set`` overrides (which component is the run
specification's :attr:`~orchestrator.core.simulation.RunSpec.scenario_component`)."""

from __future__ import annotations

import re

from orchestrator.core.errors import UserError
from orchestrator.core.ssp.read import SspArchive, read_parameter_set

__all__ = ["SCENARIO_DIR", "list_scenarios", "scenario_binding"]

SCENARIO_DIR = "resources/scenarios"


def list_scenarios(archive: SspArchive) -> list[str]:
    """The scenario names of an SSP (``resources/scenarios/<name>.ssv``), in natural order
    (``const_5`` before ``const_10``)."""
    prefix = SCENARIO_DIR + "/"
    return sorted(
        (
            n[len(prefix) : -4]
            for n in archive.names()
            if n.startswith(prefix) and n.endswith(".ssv") and "/" not in n[len(prefix) :]
        ),
        key=natural_key,
    )


def natural_key(name: str) -> tuple:
    """Sort key that orders the digit runs of ``name`` as numbers."""
    return tuple((0, int(part), "") if part.isdigit() else (1, 0, part) for part in re.split(r"(\d+)", name))


def scenario_binding(archive: SspArchive, name: str):
    """The validated parameter set of scenario ``name`` (an error lists the available ones)."""
    member = f"{SCENARIO_DIR}/{name}.ssv"
    if "/" in name or member not in archive:
        available = ", ".join(list_scenarios(archive)) or "none"
        raise UserError(f"{archive.path}: no scenario {name!r}; scenarios: {available}")
    return read_parameter_set(archive, member)
