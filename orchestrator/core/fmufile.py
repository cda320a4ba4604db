"""One FMU file, FMI 2.0 or 3.0: its members checked, extracted once, its model description read
and checked as the master needs it (:class:`FmuFile`); what it passes an FMU's binary as its
resource location (:func:`resource_location`, :func:`resource_path`).

The master speaks SSP 1.0's types: an FMI 3.0 variable's ``type`` is read as SSP's (``Float64``
as ``Real``, ``Int32`` as ``Integer``; its own is kept in ``FmuFile.fmi_types``), so connectors, parameter
sets and recordings treat both standards alike.
"""

from __future__ import annotations

import contextlib
import hashlib
import re
import shutil
import tempfile
import threading
from pathlib import Path

import fmpy
from fmpy import read_model_description

from orchestrator.core.archive import DEFAULT_LIMITS, Archive, parse_xml
from orchestrator.core.errors import UserError, one_line
from orchestrator.core.files import regular_file

__all__ = [
    "FMI_VERSIONS",
    "SSP_TYPES",
    "TOLERATED",
    "FmuFile",
    "description_problems",
    "input_aliases",
    "resource_location",
    "resource_path",
    "share_extractions",
]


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


def resource_path(unzipdir: str | Path, *, pythonfmu: bool) -> str:
    """The ``resourcePath`` to pass to ``fmi3InstantiateCoSimulation`` (FMI 3.0: a path with a
    trailing separator, not a URI). pythonfmu3 0.3.4's binary still replaces ``%20`` by a space
    and drops ``file://`` in it, so for a stock pythonfmu3 FMU a path holding either is refused
    here, and one that is not valid UTF-8 (see :func:`resource_location`)."""
    path = Path(unzipdir).absolute() / "resources"
    text = str(path) + "/"
    if pythonfmu:
        for bad, why in (("%20", "turns '%20' into a space"), ("file://", "drops 'file://'")):
            if bad in text:
                raise UserError(
                    f"cannot load a pythonfmu3 FMU extracted to {text!r}: its fmi3InstantiateCoSimulation "
                    f"{why} (set TMPDIR to another folder)"
                )
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            raise UserError(
                f"cannot load a pythonfmu3 FMU extracted to {text!r}: the path is not valid UTF-8 "
                "(set TMPDIR to another folder)"
            ) from None
    return text


# FMI 3.0 types the master handles, as SSP 1.0 names them (the FMI 2.0 names); other FMI 3.0 types
# (Float32, Int8..UInt64, Binary, Clock) keep their own names, which no SSP 1.0 connector matches
SSP_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}
FMI_VERSIONS = ("2.0", "3.0")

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
            if self.md.fmiVersion not in FMI_VERSIONS:
                raise UserError(
                    f"{self.label}: its modelDescription.xml says fmiVersion {self.md.fmiVersion!r}; "
                    "iwm-cosim runs FMI 2.0 and FMI 3.0 FMUs"
                )
            if self.md.coSimulation is None:
                raise UserError(f"{self.label}: not a co-simulation FMU (no CoSimulation element)")
            problems = description_problems(self.md) if check else []
            if problems:
                n = len(problems) - 1
                more = f" (and {n} more: iwm-cosim validate lists them)" if n else ""
                raise UserError(f"{self.label}: invalid modelDescription.xml: {problems[0]}{more}")
            self._check_members(names, slave_module)
            if self.md.fmiVersion == "3.0":
                self.resource_location = resource_path(self.unzipdir, pythonfmu=self.stock_pythonfmu)
            else:
                self.resource_location = resource_location(self.unzipdir, pythonfmu=self.stock_pythonfmu)
        except BaseException:
            self.close()
            raise
        self.fmi_version = self.md.fmiVersion
        self.fmi_types = {v.name: v.type for v in self.md.modelVariables}  # the standard's own names
        if self.fmi_version == "3.0":
            for v in self.md.modelVariables:
                v.type = SSP_TYPES.get(v.type, v.type)
        self.model_name = self.md.modelName
        self.variables = {v.name: v for v in self.md.modelVariables}
        if self._digest is not None:
            _SHARED["dirs"][self._digest] = self.unzipdir

    def _check_members(self, names: set[str], slave_module: str | None) -> None:
        """What loading needs, checked before any native code runs: the binary for this platform
        and, for a pythonfmu FMU, the slave module its ``resources/slavemodule.txt`` names (a
        missing one crashes pythonfmu's fmi2Instantiate)."""
        identifier = self.md.coSimulation.modelIdentifier
        platform = fmpy.platform_tuple if self.md.fmiVersion == "3.0" else fmpy.platform
        binary = f"binaries/{platform}/{identifier}{fmpy.sharedLibraryExtension}"
        if binary not in names:
            raise UserError(f"{self.label}: no binary for this platform ({binary} is missing)")
        backend = f"binaries/{platform}/libpythonfmu-export{fmpy.sharedLibraryExtension}"
        linux = platform in ("linux64", "x86_64-linux")
        if "resources/iwm_native/python.txt" in names and linux and backend not in names:
            runtime = "pythonfmu3" if self.md.fmiVersion == "3.0" else "pythonfmu"
            raise UserError(f"{self.label}: {backend} is missing ({runtime}'s binary, which {binary} loads)")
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
