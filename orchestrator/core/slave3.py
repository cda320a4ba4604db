"""One FMI 3.0 co-simulation instance: :class:`~orchestrator.core.slave.Slave` on fmpy's
``FMU3Slave``, the same interface to the master (batched Real transfers, named errors, FMU
state, always freed), so one system can hold FMI 2.0 and FMI 3.0 components.

What differs from FMI 2.0, and is handled here: the instance is made by
``fmi3InstantiateCoSimulation`` with a resource *path* (not a URI) and a logger without
varargs; the start and stop time go to ``fmi3EnterInitializationMode`` (there is no
``fmi3SetupExperiment``); Reals are Float64, get and set take the number of values too;
``fmi3DoStep`` says whether the FMU asks to end the simulation (a failure here: the master has
no early end) or returned early (which it does not allow: ``earlyReturnAllowed`` is false).
"""

from __future__ import annotations

import ctypes

from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import (
    FMU3Slave,
    fmi3Boolean,
    fmi3False,
    fmi3Float64,
    fmi3InstanceEnvironment,
    fmi3IntermediateUpdateCallback,
    fmi3LogMessageCallback,
    fmi3True,
    fmi3ValueReference,
    printLogMessage,
)

from orchestrator.core.errors import SimulationError, UserError
from orchestrator.core.slave import _SLAVES, RealBuffer, Slave

__all__ = ["Slave3", "slave_for"]


def _dispatch3(env, status, category, message):
    try:
        ref = _SLAVES.get(env or 0)
        slave = ref() if ref is not None else None
        if slave is not None:
            slave._log(status, category, message)
        else:  # (an instance of an FMU that is not ours, or already freed: fmpy's printer)
            printLogMessage(env, status, category or b"", message or b"")
    except Exception:  # noqa: BLE001 - never raise into C
        pass


_LOGGER3 = fmi3LogMessageCallback(_dispatch3)
_NO_UPDATE = fmi3IntermediateUpdateCallback()
_NO_VARIABLES = (fmi3ValueReference * 0)()


class Slave3(Slave):
    """One instance of an FMI 3.0 co-simulation FMU (see the module docstring)."""

    SETTERS = {
        "Real": ("setFloat64", float),
        "Integer": ("setInt32", int),
        "Enumeration": ("setInt64", int),
        "Boolean": ("setBoolean", bool),
        "String": ("setString", str),
    }
    GETTERS = {
        "Real": "getFloat64",
        "Integer": "getInt32",
        "Enumeration": "getInt64",
        "Boolean": "getBoolean",
        "String": "getString",
    }
    STATE_CALLS = {
        "get": ("fmi3GetFMUState", "getFMUState"),
        "set": ("fmi3SetFMUState", "setFMUState"),
        "free": ("fmi3FreeFMUState", "freeFMUState"),
        "serialize": ("fmi3SerializeFMUState", "serializeFMUState"),
        "deserialize": ("fmi3DeserializeFMUState", "deserializeFMUState"),
    }
    GET_REAL, SET_REAL = "fmi3GetFloat64", "fmi3SetFloat64"

    def instantiate(self) -> None:
        md = self.fmu_file.md
        try:
            self.fmu = FMU3Slave(
                guid=md.instantiationToken,
                unzipDirectory=str(self.fmu_file.unzipdir),
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=self.name,
            )
        except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception (no/bad library)
            raise UserError(f"{self.label} ({self.fmu_file.label}): cannot load its binary: {exc}") from None
        # fmpy's FMU3Slave.instantiate passes no instance environment, which the logger needs
        self.fmu.logMessage, self.fmu.intermediateUpdate = _LOGGER3, _NO_UPDATE
        self.fmu.component = self.fmu.fmi3InstantiateCoSimulation(
            self.name.encode("utf-8"),
            md.instantiationToken.encode("utf-8"),
            self.fmu_file.resource_location.encode("utf-8"),
            fmi3False,
            fmi3True,
            fmi3False,
            fmi3False,
            _NO_VARIABLES,
            0,
            fmi3InstanceEnvironment(self._env),
            _LOGGER3,
            _NO_UPDATE,
        )
        if not self.fmu.component:
            self.fmu.freeLibrary()
            self.fmu = None
            raise SimulationError(
                f"{self.label}: fmi3InstantiateCoSimulation failed (returned NULL): {self.reason()}"
            )
        self.instantiated = True
        f = self.fmu._functions
        self._c = self.fmu.component
        self._c_get, self._c_set, self._c_step = f["fmi3GetFloat64"], f["fmi3SetFloat64"], f["fmi3DoStep"]
        self._event, self._terminate = fmi3Boolean(), fmi3Boolean()
        self._early, self._last = fmi3Boolean(), fmi3Float64()
        outs = (self._event, self._terminate, self._early, self._last)
        self._step_out = tuple(ctypes.byref(x) for x in outs)

    def setup(self, start_time: float, stop_time: float | None = None) -> None:
        try:
            self.fmu.enterInitializationMode(startTime=start_time, stopTime=stop_time)
        except FMICallException as exc:
            raise self._fail(exc, exc.function, start_time) from None

    def get(self, buf: RealBuffer, time: float | None = None) -> None:
        """One fmi3GetFloat64 into ``buf.values``."""
        n = len(buf)
        status = self._c_get(self._c, buf._vr_c, n, buf._ptr, n)
        if status > 1:
            raise self._fail(FMICallException("fmi3GetFloat64", status), "fmi3GetFloat64", time)

    def set(self, buf: RealBuffer, time: float | None = None) -> None:
        """One fmi3SetFloat64 from ``buf.values``."""
        n = len(buf)
        status = self._c_set(self._c, buf._vr_c, n, buf._ptr, n)
        if status > 1:
            raise self._fail(FMICallException("fmi3SetFloat64", status), "fmi3SetFloat64", time)

    def do_step(self, time: float, step: float) -> None:
        no_prior_state = fmi3True if self._states_held == 0 else fmi3False
        status = self._c_step(self._c, time, step, no_prior_state, *self._step_out)
        if status > 1:
            raise self._fail(FMICallException("fmi3DoStep", status), "fmi3DoStep", time)
        if self._terminate.value or self._early.value:
            self.failed = True
            what = "asked to terminate the simulation" if self._terminate.value else "returned early"
            raise SimulationError(
                f"{self.label}: fmi3DoStep at t={time:.9g} s {what} (at t={self._last.value:.9g} s), "
                "which a fixed-step co-simulation cannot follow",
                time=time,
                instance=self.name,
            )


def slave_for(name: str, fmu, **kwargs) -> Slave:
    """An instance of ``fmu`` (a :class:`~orchestrator.core.fmufile.FmuFile`) for its standard:
    a :class:`Slave` (FMI 2.0) or a :class:`Slave3` (FMI 3.0); ``kwargs`` as :class:`Slave`'s."""
    return (Slave3 if fmu.fmi_version == "3.0" else Slave)(name, fmu, **kwargs)
