"""One FMU instance: fmpy's ``FMU2Slave`` with its log captured, batched Real transfers on
precomputed value-reference arrays, FMI errors turned into named messages, and always freed.

An :class:`~orchestrator.core.fmufile.FmuFile` is one FMU file, FMI 2.0 or 3.0, checked and
extracted once; several :class:`Slave` instances share it. An FMI 3.0 FMU's instance is
:mod:`orchestrator.core.slave3`'s ``Slave3`` (``slave_for`` there picks the one of a file).
"""

from __future__ import annotations

import ctypes
import itertools
import logging
import weakref
from collections import deque

import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2False,
    fmi2Real,
    fmi2True,
    fmi2ValueReference,
)
from fmpy.logging import addLoggerProxy

from orchestrator.core.errors import SimulationError, UserError
from orchestrator.core.fmufile import (  # re-exported: where they were found before
    FmuFile,
    description_problems,
    input_aliases,
    resource_location,
    share_extractions,
)

__all__ = [
    "FmuFile",
    "RealBuffer",
    "Slave",
    "description_problems",
    "input_aliases",
    "resource_location",
    "share_extractions",
]

log = logging.getLogger("orchestrator.fmu")
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_LEVEL = {0: logging.DEBUG, 1: logging.WARNING}

# fmpy's C logger proxy (which formats the variadic message) keeps ONE Python logger for the
# whole process, so every instance gets the same dispatcher; each instance's callbacks carry
# its own componentEnvironment, which the FMU passes back with every message. Messages of
# FMUs that are not ours (fmpy's default callbacks) still go to fmpy's default printer.
_SLAVES: dict[int, weakref.ref] = {}
_NEXT_ID = itertools.count(1)


def _dispatch(env, instance, status, category, message):
    try:
        ref = _SLAVES.get(env or 0)
        slave = ref() if ref is not None else None
        if slave is not None:
            slave._log(status, category, message)
        else:
            printLogMessage(env, instance, status, category, message or b"")
    except Exception:  # noqa: BLE001 - never raise into C
        pass


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)


class RealBuffer:
    """A fixed list of Real variables of one slave: value references as a ctypes array and values
    as a numpy array (possibly a view into a larger one), for one batched get or set."""

    __slots__ = ("names", "vrs", "values", "_vr_c", "_ptr")

    def __init__(self, names: list[str], vrs: list[int], values: np.ndarray | None = None):
        self.names = list(names)
        self.vrs = np.asarray(vrs, dtype=np.uint32)
        self.values = np.zeros(len(names)) if values is None else values
        if self.values.shape != (len(names),) or not self.values.flags.c_contiguous:
            raise ValueError("values must be a contiguous float64 vector of the same length")
        self._vr_c = (fmi2ValueReference * len(names))(*[int(v) for v in vrs])
        self._ptr = self.values.ctypes.data_as(ctypes.POINTER(fmi2Real))

    def __len__(self):
        return len(self.names)


class Slave:
    """One instance of an FMU.

    Args:
        name: the instance name (the SSD component name).
        fmu: the :class:`FmuFile` it instantiates.
        max_messages: how many log messages are kept for error reports.
    """

    def __init__(self, name: str, fmu: FmuFile, *, max_messages: int = 200):
        self.name = name
        self.fmu_file = fmu
        self.messages: deque[tuple[str, str, str]] = deque(maxlen=max_messages)
        self.fmu: FMU2Slave | None = None
        self.instantiated = False
        self.initialized = False
        self.freed = False
        self.failed = False
        self.status = 0  # the worst fmi2Status a call returned (3 error, 4 fatal: see free)
        self._states_held = 0  # FMU states got and not freed (a step then may be rolled back)
        self._env = next(_NEXT_ID)
        _SLAVES[self._env] = weakref.ref(self)
        self._callbacks = fmi2CallbackFunctions()  # kept on self: it must outlive the instance
        self._callbacks.logger = _LOGGER
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.componentEnvironment = self._env

    # fmpy's method (and the conversion of a value) for each variable type (SSP's names)
    SETTERS = {
        "Real": ("setReal", float),
        "Integer": ("setInteger", int),
        "Enumeration": ("setInteger", int),
        "Boolean": ("setBoolean", bool),
        "String": ("setString", str),
    }
    GETTERS = {
        "Real": "getReal",
        "Integer": "getInteger",
        "Enumeration": "getInteger",
        "Boolean": "getBoolean",
        "String": "getString",
    }
    # FMU state: (the FMI function in messages, fmpy's method)
    STATE_CALLS = {
        "get": ("fmi2GetFMUstate", "getFMUstate"),
        "set": ("fmi2SetFMUstate", "setFMUstate"),
        "free": ("fmi2FreeFMUstate", "freeFMUstate"),
        "serialize": ("fmi2SerializeFMUstate", "serializeFMUstate"),
        "deserialize": ("fmi2DeSerializeFMUstate", "deSerializeFMUstate"),
    }
    GET_REAL, SET_REAL = "fmi2GetReal", "fmi2SetReal"

    @property
    def label(self) -> str:
        return f"{self.name} ({self.fmu_file.model_name})"

    # -- log ---------------------------------------------------------------------------------
    def _log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        label = STATUS[status] if 0 <= status < len(STATUS) else str(status)
        self.messages.append((label, (category or b"").decode("utf-8", "replace"), text))
        log.log(_LEVEL.get(status, logging.INFO), "%s [%s] %s", self.name, label, text)

    def reason(self) -> str:
        """The FMU's most recent error (or else warning) message, without a leading repeat of
        the instance's name, for error reports."""
        for level in (("error", "fatal", "discard"), ("warning",)):
            for status, _, text in reversed(self.messages):
                if status in level:
                    return self._strip(text)
        return "the FMU logged no reason"

    def has_error(self) -> bool:
        return any(status in ("error", "fatal", "discard") for status, _, _ in self.messages)

    def _strip(self, text: str) -> str:
        prefixes = (f"{self.label}: ", f"{self.name}: cannot step: ", f"{self.name}: ")
        changed = True
        while changed:
            changed = False
            for p in prefixes:
                if text.startswith(p):
                    text, changed = text[len(p) :], True
        return text

    def _fail(self, exc: FMICallException, what: str, time: float | None) -> SimulationError:
        self.failed = True
        # fmi2Pending (a co-simulation call that returns later: we never ask for one) or an
        # unknown status counts as an error, not a fatal one (which would leave it unfreed)
        status = exc.status if isinstance(exc.status, int) and 0 <= exc.status <= 4 else 3
        self.status = max(self.status, status)
        if self.status >= 4:
            self.fmu_file.fatal = True
        status = STATUS[exc.status] if 0 <= exc.status < len(STATUS) else exc.status
        at = f" at t={time:.9g} s" if time is not None else ""
        return SimulationError(
            f"{self.label}: {what} returned {status}{at}: {self.reason()}", time=time, instance=self.name
        )

    # -- life cycle ----------------------------------------------------------------------------
    def instantiate(self) -> None:
        md = self.fmu_file.md
        try:
            self.fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=str(self.fmu_file.unzipdir),
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=self.name,
            )
        except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception (no/bad library)
            raise UserError(f"{self.label} ({self.fmu_file.label}): cannot load its binary: {exc}") from None
        addLoggerProxy(ctypes.byref(self._callbacks))  # (re)claims the proxy's one logger
        # fmpy's FMU2Slave.instantiate passes Path.as_uri(), which pythonfmu's binary cannot read
        # for many legal paths (see resource_location); the same call with the location it reads
        self.fmu.callbacks = self._callbacks
        self.fmu.component = self.fmu.fmi2Instantiate(
            self.name.encode("utf-8"),
            fmi2CoSimulation,
            md.guid.encode("utf-8"),
            self.fmu_file.resource_location.encode("utf-8"),
            ctypes.byref(self._callbacks),
            fmi2False,
            fmi2True,
        )
        if not self.fmu.component:
            self.fmu.freeLibrary()
            self.fmu = None
            raise SimulationError(f"{self.label}: fmi2Instantiate failed (returned NULL): {self.reason()}")
        self.instantiated = True
        f = self.fmu._functions
        self._c = self.fmu.component
        self._c_get, self._c_set, self._c_step = f["fmi2GetReal"], f["fmi2SetReal"], f["fmi2DoStep"]

    def setup(self, start_time: float, stop_time: float | None = None) -> None:
        try:
            self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
            self.fmu.enterInitializationMode()
        except FMICallException as exc:
            raise self._fail(exc, exc.function, start_time) from None

    def exit_initialization(self, time: float) -> None:
        try:
            self.fmu.exitInitializationMode()
        except FMICallException as exc:
            raise self._fail(exc, exc.function, time) from None
        self.initialized = True

    def set_values(self, values: list[tuple[str, object]], time: float | None = None) -> None:
        """Set named variables of any type, one batched call per type (parameters, held inputs)."""
        groups: dict[str, tuple[list[int], list]] = {}
        for name, value in values:
            var = self.fmu_file.variables[name]
            vrs, vals = groups.setdefault(var.type, ([], []))
            vrs.append(var.valueReference)
            vals.append(value)
        try:
            for kind, (vrs, vals) in groups.items():
                method, convert = self.SETTERS[kind]
                getattr(self.fmu, method)(vrs, [convert(v) for v in vals])
        except FMICallException as exc:
            raise self._fail(exc, exc.function, time) from None

    def get_values(self, names: list[str]) -> list:
        """Read named variables of any type (for tests and reports, not the step loop)."""
        out = []
        for name in names:
            var = self.fmu_file.variables[name]
            if var.type not in self.GETTERS:
                raise UserError(f"{self.label}: {name} is a {var.type}, which iwm-cosim does not read")
            get = getattr(self.fmu, self.GETTERS[var.type])
            try:
                value = get([var.valueReference])[0]
            except FMICallException as exc:
                raise self._fail(exc, exc.function, None) from None
            out.append(bool(value) if var.type == "Boolean" else value)
        return out

    def real_buffer(self, names: list[str], values: np.ndarray | None = None) -> RealBuffer:
        return RealBuffer(names, [self.fmu_file.variables[n].valueReference for n in names], values)

    # -- the step loop: one FMI call each ---------------------------------------------------------
    # The step loop calls the C functions fmpy loaded directly (fmpy's wrapper adds a Python
    # layer per call) and checks the status itself: > fmi2Warning is a failure.
    def get(self, buf: RealBuffer, time: float | None = None) -> None:
        """One fmi2GetReal into ``buf.values``."""
        status = self._c_get(self._c, buf._vr_c, len(buf), buf._ptr)
        if status > 1:
            raise self._fail(FMICallException("fmi2GetReal", status), "fmi2GetReal", time)

    def set(self, buf: RealBuffer, time: float | None = None) -> None:
        """One fmi2SetReal from ``buf.values``."""
        status = self._c_set(self._c, buf._vr_c, len(buf), buf._ptr)
        if status > 1:
            raise self._fail(FMICallException("fmi2SetReal", status), "fmi2SetReal", time)

    def get_each(self, buf: RealBuffer, time: float | None = None) -> None:
        """Per-variable get of each Real (what a naive master does; for the benchmark)."""
        get = getattr(self.fmu, self.GETTERS["Real"])
        try:
            for i, vr in enumerate(buf.vrs):
                buf.values[i] = get([int(vr)])[0]
        except FMICallException as exc:
            raise self._fail(exc, self.GET_REAL, time) from None

    def set_each(self, buf: RealBuffer, time: float | None = None) -> None:
        """Per-variable set of each Real (for the benchmark)."""
        set_ = getattr(self.fmu, self.SETTERS["Real"][0])
        try:
            for vr, value in zip(buf.vrs, buf.values, strict=True):
                set_([int(vr)], [float(value)])
        except FMICallException as exc:
            raise self._fail(exc, self.SET_REAL, time) from None

    def do_step(self, time: float, step: float) -> None:
        # noSetFMUstatePriorToCurrentPoint: true unless a state of this instance is held
        status = self._c_step(self._c, time, step, self._states_held == 0)
        if status > 1:
            raise self._fail(FMICallException("fmi2DoStep", status), "fmi2DoStep", time)

    # -- FMU state (fmi2GetFMUstate & co.; the FMU must declare canGetAndSetFMUstate) ------------
    def get_state(self):
        """The instance's current state (an opaque FMU state; free it with :meth:`free_state`)."""
        state = self._state_call("get")
        self._states_held += 1
        return state

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state` or :meth:`deserialize_state`."""
        self._state_call("set", state)
        if self.has_error():  # our FMUs refuse a foreign state by logging, then failing the instance
            raise SimulationError(f"{self.label}: {self.reason()}", instance=self.name)

    def free_state(self, state) -> None:
        self._states_held = max(self._states_held - 1, 0)
        self._state_call("free", state)

    def serialize_state(self, state) -> bytes:
        return bytes(self._state_call("serialize", state))

    def deserialize_state(self, data: bytes):
        state = self._state_call("deserialize", data)
        self._states_held += 1
        return state

    def _state_call(self, call: str, *args):
        what, method = self.STATE_CALLS[call]
        if not (self.fmu_file.md.coSimulation.canGetAndSetFMUstate or call == "free"):
            raise UserError(f"{self.label}: the FMU cannot get and set its state (canGetAndSetFMUstate)")
        try:
            return getattr(self.fmu, method)(*args)
        except FMICallException as exc:
            raise self._fail(exc, what, None) from None

    def free(self) -> None:
        """Terminate (if initialized) and free the instance; never raises, safe to call twice.

        FMI 2.0 (section 4.2.4, the state machine) bounds what may follow a failure: after
        ``fmi2Error`` only ``fmi2FreeInstance`` (no ``fmi2Terminate``); after ``fmi2Fatal`` no
        call at all, on any instance of that FMU. pythonfmu's binary, for one, crashes in
        ``fmi2Terminate`` after its ``do_step`` raised. A fatal instance is therefore left as it
        is (its memory with it: the process is about to report the failure)."""
        if self.fmu is None or self.freed:
            return
        self.freed = True
        try:
            self._release()
        finally:
            _SLAVES.pop(self._env, None)  # after the calls: what the FMU logs in them is its own

    def _release(self) -> None:
        if self.fmu_file.fatal:
            log.debug("%s: not freed: its FMU returned fmi2Fatal, after which FMI allows no call", self.name)
            return
        if self.initialized and self.status < 3:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - a failed instance may refuse; free it anyway
                pass
        try:
            self.fmu.freeInstance()
        except Exception:  # noqa: BLE001
            pass
