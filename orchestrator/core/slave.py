"""One FMU instance: fmpy's ``FMU2Slave`` with its log captured, batched Real transfers on
precomputed value-reference arrays, FMI errors turned into named messages, and always freed.

An :class:`FmuFile` is one FMU file, checked and extracted once; several :class:`Slave`
instances share it.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import itertools
import logging
import re
import shutil
import tempfile
import threading
import weakref
from collections import deque
from pathlib import Path

import fmpy
import numpy as np
from fmpy import calloc, free, read_model_description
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

from orchestrator.core.archive import DEFAULT_LIMITS, Archive, parse_xml
from orchestrator.core.errors import SimulationError, UserError, one_line
from orchestrator.core.files import regular_file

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


def resource_location(unzipdir: str | Path, *, pythonfmu: bool) -> str:
    """The ``fmuResourceLocation`` to pass to ``fmi2Instantiate`` for an FMU extracted to ``unzipdir``.

    FMI 2.0 asks for a URI, and fmpy passes ``Path.as_uri()``, which percent-encodes every
    character but letters, digits, ``-._~`` and ``/``. pythonfmu 0.7.0's ``fmi2Instantiate``
    does not decode it: it removes ``file://`` and replaces ``%20`` by a space, nothing else, so
    for a folder with any of ``[]=%#?;()!,+'@&$*:`` or a non-ASCII letter in its path it looks for
    ``resources/slavemodule.txt`` in a folder that does not exist, finds no class, and calls a
    null pointer (a segmentation fault, nothing on stderr). A pythonfmu FMU is therefore given
    ``file://`` and the path as it is, which that binary reads correctly; any other FMU gets the
    standard URI. Two paths cannot be expressed to pythonfmu's binary at all, and are refused
    here, before any native code runs: one containing ``%20`` (it would become a space) and one
    that is not valid UTF-8.
    """
    path = Path(unzipdir).absolute() / "resources"
    if not pythonfmu:
        return path.as_uri()
    text = str(path)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise UserError(
            f"cannot load a pythonfmu FMU extracted to {text!r}: the path is not valid UTF-8, which "
            "pythonfmu's fmi2Instantiate cannot read (set TMPDIR to another folder)"
        ) from None
    if "%20" in text:
        raise UserError(
            f"cannot load a pythonfmu FMU extracted to {text!r}: the path contains '%20', which "
            "pythonfmu's fmi2Instantiate turns into a space (set TMPDIR to another folder)"
        )
    return "file://" + text


# fmpy's findings the master can run with: a stock pythonfmu FMU lists no InitialUnknowns (the
# master propagates values in initialization mode instead)
TOLERATED = ("ModelStructure/InitialUnknowns",)
_NAME = re.compile(
    r"(?P<id>[A-Za-z_][A-Za-z_0-9]*(\[[0-9]+(,[0-9]+)*\])?(\.[A-Za-z_][A-Za-z_0-9]*(\[[0-9]+(,[0-9]+)*\])?)*)"
)
_DER = re.compile(r"der\((?P<id>.*?)(,[0-9]+)?\)")


def _structured_name_ok(name: str) -> bool | None:
    """Whether ``name`` follows FMI 2.0's structured naming grammar (section 2.2.9): decided
    here for every name without a quoted part, ``None`` (ask fmpy's full parser) for the rest."""
    if "'" in name:
        return None
    m = _DER.fullmatch(name)
    return _NAME.fullmatch(m.group("id") if m else name) is not None


def description_problems(md) -> list[str]:
    """What is wrong with a model description that the master must not run with: fmpy's checks
    of ``iwm-cosim validate`` (ModelStructure listing exactly the outputs, start values,
    causality/variability/initial combinations, units, unique and legal names), less the
    :data:`TOLERATED` ones, and an input aliased to another variable (one valueReference: the
    master would feed the input into that variable, a force read back as something else).

    fmpy's name check is a general parser, slow enough to double a short run's start-up (it
    runs once per name); names without a quoted part are checked by :func:`_structured_name_ok`
    instead, the same grammar."""
    from fmpy.validation import _validate_variable_names, validate_model_description

    found = validate_model_description(md, validate_model_structure=True)
    problems = [p for p in found if not p.startswith(TOLERATED)]
    if md.variableNamingConvention == "structured":
        verdicts = {v.name: _structured_name_ok(v.name) for v in md.modelVariables}
        for name, ok in verdicts.items():
            if ok is False:
                problems.append(f'"{name}" is not a legal variable name for naming convention "structured"')
        if None in verdicts.values():
            problems += _validate_variable_names(md)
    else:
        problems += _validate_variable_names(md)
    return problems + input_aliases(md)


def input_aliases(md) -> list[str]:
    """An input that shares its valueReference (and type) with an output, a parameter or another
    input, named: setting it would set them. (FMI 2.0 allows alias sets, and a Modelica export
    routinely aliases an input with a local such as ``gain.u``: those are left alone.)"""
    problems = []
    by_ref: dict[tuple[str, int], list] = {}
    for v in md.modelVariables:
        by_ref.setdefault((v.type, v.valueReference), []).append(v)
    for (kind, vr), group in by_ref.items():
        inputs = [v for v in group if v.causality == "input"]
        clash = (
            [v for v in group if v.causality in ("input", "output", "parameter") and v is not inputs[0]]
            if inputs
            else []
        )
        if clash:
            others = ", ".join(f"{v.name!r} ({v.causality})" for v in clash)
            problems.append(
                f"input {inputs[0].name!r} shares {kind} valueReference {vr} with {others}: setting "
                "the input would set them too"
            )
    return problems


_SHARED: dict | None = None


def share_extractions(root: str | Path) -> None:
    """From now on in this process, extract each FMU (by the sha256 of its file) once, into a
    folder under ``root``, and keep it there for later runs (removing ``root`` is the caller's).

    For a process that runs many systems, a sweep's worker: every run extracts its FMUs to a new
    folder, and a binary loaded from a new path is loaded anew -- and pythonfmu's binaries, ours
    included, are never unloaded (``dlclose`` leaves them mapped), so each run would leave about
    1 MB behind. From one folder the dynamic linker hands back the library already loaded."""
    global _SHARED
    Path(root).mkdir(parents=True, exist_ok=True)
    _SHARED = {"root": str(root), "dirs": {}, "lock": threading.Lock()}  # a worker's threads share it


class FmuFile:
    """A checked FMU file, extracted once: model description and variables by name.

    Args:
        path: the ``.fmu`` file.
        label: how the FMU is named in messages (e.g. its member name in the SSP).
        tmpdir: where to extract it (default: a new temporary folder, removed by :meth:`close`).
        check: refuse a model description with :func:`description_problems` (``False``: for
            ``iwm-cosim validate``, which lists them all).
    """

    def __init__(
        self, path: str | Path, *, label: str | None = None, tmpdir: Path | None = None, check: bool = True
    ):
        with _SHARED["lock"] if _SHARED is not None else contextlib.nullcontext():
            self._open(path, label, tmpdir, check)

    def _open(self, path, label, tmpdir, check) -> None:
        self.path = Path(path)
        self.label = label or str(self.path)
        self._own_tmp = tmpdir is None
        self.unzipdir: Path | None = None
        self.fatal = False  # an instance returned fmi2Fatal: no FMI call on any of its instances
        self._digest = None
        if self.path.is_dir():
            raise UserError(f"{self.label}: not an FMU file (a folder)")
        shared = None
        if _SHARED is not None:  # one extraction per content for the process (share_extractions)
            regular_file(self.path, self.label, DEFAULT_LIMITS.max_total_bytes)
            with open(self.path, "rb") as f:
                self._digest = hashlib.file_digest(f, "sha256").hexdigest()
            shared = _SHARED["dirs"].get(self._digest)
            # a new folder per extraction: after a fatal one, the binary loads afresh, elsewhere
            tmpdir = shared or Path(tempfile.mkdtemp(prefix=self._digest[:12] + "_", dir=_SHARED["root"]))
            self._own_tmp = False
        with Archive(self.path, label=self.label) as zf:  # the same member checks as an SSP archive
            if "modelDescription.xml" not in zf:
                raise UserError(f"{self.label}: not an FMU (no modelDescription.xml)")
            parse_xml(zf.read("modelDescription.xml"), zf.label("modelDescription.xml"))
            names = set(zf.names())
            slave_module = (
                zf.read("resources/slavemodule.txt").decode("utf-8", "replace").strip()
                if "resources/slavemodule.txt" in names
                else None
            )
            # pythonfmu's own binary misreads most file URIs (resource_location); an FMU whose
            # binary is the iwm-cosim native layer (docs/design.md) reads any, as FMI asks
            self.stock_pythonfmu = slave_module is not None and "resources/iwm_native/python.txt" not in names
            # every member is read (and so decompressed and CRC-checked) here, with errors naming
            # the member, before any native code runs
            self.unzipdir = Path(tmpdir) if tmpdir is not None else Path(tempfile.mkdtemp(prefix="iwm_fmu_"))
            try:
                if shared is None:
                    self.unzipdir.mkdir(parents=True, exist_ok=True)
                    for name in sorted(names):
                        zf.file(name, self.unzipdir)
            except BaseException:
                self.close()
                raise
        try:
            try:
                self.md = read_model_description(str(self.unzipdir))
            except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exceptions for invalid FMUs
                reason = one_line(exc).replace(str(self.unzipdir), self.label)
                raise UserError(f"{self.label}: invalid modelDescription.xml: {reason}") from None
            if self.md.fmiVersion != "2.0" or self.md.coSimulation is None:
                raise UserError(f"{self.label}: not an FMI 2.0 co-simulation FMU")
            problems = description_problems(self.md) if check else []
            if problems:
                n = len(problems) - 1
                more = f" (and {n} more: iwm-cosim validate lists them)" if n else ""
                raise UserError(f"{self.label}: invalid modelDescription.xml: {problems[0]}{more}")
            self._check_members(names, slave_module)
            self.resource_location = resource_location(self.unzipdir, pythonfmu=self.stock_pythonfmu)
        except BaseException:
            self.close()
            raise
        self.model_name = self.md.modelName
        self.variables = {v.name: v for v in self.md.modelVariables}
        if self._digest is not None:
            _SHARED["dirs"][self._digest] = self.unzipdir

    def _check_members(self, names: set[str], slave_module: str | None) -> None:
        """What loading needs, checked before any native code runs: the binary for this platform
        and, for a pythonfmu FMU, the slave module its ``resources/slavemodule.txt`` names (a
        missing one crashes pythonfmu's fmi2Instantiate)."""
        identifier = self.md.coSimulation.modelIdentifier
        binary = f"binaries/{fmpy.platform}/{identifier}{fmpy.sharedLibraryExtension}"
        if binary not in names:
            raise UserError(f"{self.label}: no binary for this platform ({binary} is missing)")
        backend = f"binaries/{fmpy.platform}/libpythonfmu-export{fmpy.sharedLibraryExtension}"
        if "resources/iwm_native/python.txt" in names and fmpy.platform == "linux64" and backend not in names:
            raise UserError(f"{self.label}: {backend} is missing (pythonfmu's binary, which {binary} loads)")
        module = slave_module
        if module is not None and not {f"resources/{module}.py", f"resources/{module}/__init__.py"} & names:
            raise UserError(
                f"{self.label}: resources/slavemodule.txt names {module!r}, which is not in resources/"
            )

    def feedthrough(self) -> dict[str, set[str]]:
        """Output name -> the inputs it depends on directly (ModelStructure; absent = all)."""
        inputs = {v.name for v in self.md.modelVariables if v.causality == "input"}
        listed = {}
        for u in self.md.outputs:
            deps = u.dependencies
            listed[u.variable.name] = (
                set(inputs) if deps is None else {d.name for d in deps if d.causality == "input"}
            )
        for v in self.md.modelVariables:
            if v.causality == "output" and v.name not in listed:
                listed[v.name] = set(inputs)
        return listed

    def close(self) -> None:
        if self._own_tmp and self.unzipdir is not None:
            shutil.rmtree(self.unzipdir, ignore_errors=True)
        if self.fatal and _SHARED is not None:  # its binary's state is not to be trusted again
            _SHARED["dirs"].pop(self._digest, None)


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
        self._env = next(_NEXT_ID)
        _SLAVES[self._env] = weakref.ref(self)
        self._callbacks = fmi2CallbackFunctions()  # kept on self: it must outlive the instance
        self._callbacks.logger = _LOGGER
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.componentEnvironment = self._env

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
                if kind == "Real":
                    self.fmu.setReal(vrs, [float(v) for v in vals])
                elif kind in ("Integer", "Enumeration"):
                    self.fmu.setInteger(vrs, [int(v) for v in vals])
                elif kind == "Boolean":
                    self.fmu.setBoolean(vrs, [bool(v) for v in vals])
                elif kind == "String":
                    self.fmu.setString(vrs, [str(v) for v in vals])
        except FMICallException as exc:
            raise self._fail(exc, exc.function, time) from None

    def get_values(self, names: list[str]) -> list:
        """Read named variables of any type (for tests and reports, not the step loop)."""
        out = []
        for name in names:
            var = self.fmu_file.variables[name]
            get = {
                "Real": self.fmu.getReal,
                "Integer": self.fmu.getInteger,
                "Enumeration": self.fmu.getInteger,
                "Boolean": self.fmu.getBoolean,
                "String": self.fmu.getString,
            }[var.type]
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
        """Per-variable fmi2GetReal (what a naive master does; for the benchmark)."""
        try:
            for i, vr in enumerate(buf.vrs):
                buf.values[i] = self.fmu.getReal([int(vr)])[0]
        except FMICallException as exc:
            raise self._fail(exc, "fmi2GetReal", time) from None

    def set_each(self, buf: RealBuffer, time: float | None = None) -> None:
        """Per-variable fmi2SetReal (for the benchmark)."""
        try:
            for vr, value in zip(buf.vrs, buf.values, strict=True):
                self.fmu.setReal([int(vr)], [float(value)])
        except FMICallException as exc:
            raise self._fail(exc, "fmi2SetReal", time) from None

    def do_step(self, time: float, step: float) -> None:
        status = self._c_step(self._c, time, step, 1)
        if status > 1:
            raise self._fail(FMICallException("fmi2DoStep", status), "fmi2DoStep", time)

    # -- FMU state (fmi2GetFMUstate & co.; the FMU must declare canGetAndSetFMUstate) ------------
    def get_state(self):
        """The instance's current state (an opaque fmi2FMUstate; free it with :meth:`free_state`)."""
        return self._state_call("fmi2GetFMUstate", self.fmu.getFMUstate)

    def set_state(self, state) -> None:
        """Restore a state from :meth:`get_state` or :meth:`deserialize_state`."""
        self._state_call("fmi2SetFMUstate", self.fmu.setFMUstate, state)
        if self.has_error():  # our FMUs refuse a foreign state by logging, then failing the instance
            raise SimulationError(f"{self.label}: {self.reason()}", instance=self.name)

    def free_state(self, state) -> None:
        self._state_call("fmi2FreeFMUstate", self.fmu.freeFMUstate, state)

    def serialize_state(self, state) -> bytes:
        return bytes(self._state_call("fmi2SerializeFMUstate", self.fmu.serializeFMUstate, state))

    def deserialize_state(self, data: bytes):
        return self._state_call("fmi2DeSerializeFMUstate", self.fmu.deSerializeFMUstate, data)

    def _state_call(self, what: str, fn, *args):
        if not (self.fmu_file.md.coSimulation.canGetAndSetFMUstate or what == "fmi2FreeFMUstate"):
            raise UserError(f"{self.label}: the FMU cannot get and set its state (canGetAndSetFMUstate)")
        try:
            return fn(*args)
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
