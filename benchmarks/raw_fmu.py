"""An FMU driven directly through fmpy, no master: what the timing benchmarks step by hand."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["initialised_slave"]


@contextmanager
def initialised_slave(path: Path, instance_name: str = "bench") -> Iterator[tuple[object, object, dict]]:
    """fmpy's ``FMU2Slave`` of the FMU at ``path``, extracted, instantiated and initialised at
    t = 0 with its default parameters: yields ``(fmu, model description, name → value
    reference)``; terminated and freed on leaving."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=instance_name,
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    try:
        yield fmu, md, vr
    finally:
        fmu.terminate()
        fmu.freeInstance()
