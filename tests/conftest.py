"""Shared test fixtures: paths of the built FMUs, and a small in-process FMU runner."""

from __future__ import annotations

from pathlib import Path

import pytest
import pythonfmu  # noqa: F401 - the installed one, before any FMU's bundled copy can shadow it

ROOT = Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "build" / "fmus"
SSP_DIR = ROOT / "build" / "ssp"


def built_fmu(name: str) -> Path:
    path = FMU_DIR / f"{name}.fmu"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make fmus` (make test does)")
    return path


class FmuRunner:
    """One instance of an FMU, loaded with fmpy in this process (tests only)."""

    def __init__(self, path: Path, instance_name: str = "inst", unzipdir: Path | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(path))
        self.unzipdir = unzipdir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(self.unzipdir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        # as the orchestrator instantiates (fmpy's percent-encoded URI crashes pythonfmu's binary
        # for a temporary folder with URI-special characters in its path)
        from ctypes import byref

        from fmpy.fmi2 import defaultCallbacks, fmi2CoSimulation, fmi2False, fmi2True

        from orchestrator.slave import resource_location

        self.fmu.callbacks = defaultCallbacks
        location = resource_location(self.unzipdir, pythonfmu=True).encode()
        name, guid = instance_name.encode(), self.md.guid.encode()
        self.fmu.component = self.fmu.fmi2Instantiate(
            name, fmi2CoSimulation, guid, location, byref(defaultCallbacks), fmi2False, fmi2True
        )
        assert self.fmu.component, f"fmi2Instantiate of {path} returned NULL"
        self.time = 0.0

    def init(self, start_time: float = 0.0, **params):
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        self.set(**params)
        self.fmu.exitInitializationMode()
        self.time = start_time
        return self

    def set(self, **values):
        by_type: dict[str, dict] = {}
        for name, value in values.items():
            by_type.setdefault(self.var[name].type, {})[self.vr[name]] = value
        if "Real" in by_type:
            self.fmu.setReal(list(by_type["Real"]), [float(v) for v in by_type["Real"].values()])
        if "Integer" in by_type:
            self.fmu.setInteger(list(by_type["Integer"]), [int(v) for v in by_type["Integer"].values()])
        if "Boolean" in by_type:
            self.fmu.setBoolean(list(by_type["Boolean"]), [bool(v) for v in by_type["Boolean"].values()])

    def get(self, *names):
        values = self.fmu.getReal([self.vr[n] for n in names])
        return values[0] if len(names) == 1 else values

    def step(self, h: float):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def free(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()


# A process that ran pythonfmu 0.7.0 FMUs can abort in pythonfmu's own exit-time destructor (a use
# after free, see orchestrator.cli.entry), turning a green run red in a few runs in 100. The main
# pytest process therefore leaves through os._exit with pytest's status once everything is
# reported (xdist workers are left alone: the controller does not read their exit status).
_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if _EXIT_STATUS and not hasattr(config, "workerinput"):
        import os
        import sys

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])
