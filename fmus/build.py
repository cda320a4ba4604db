"""Build the iwm-cosim FMUs (``python -m fmus.build [--out build/fmus] [--fmi 2|3] [NAME ...]``).

Each model is built twice from the same slave and model code: as an FMI 2.0 co-simulation FMU
(pythonfmu 0.7, ``<out>/<Name>.fmu``) and as an FMI 3.0 one (pythonfmu3 0.3,
``<out>/fmi3/<Name>.fmu``). The two bundles differ only in ``slaves/standard.py``, which names
the standard (:mod:`fmus.slaves.fmi` imports that runtime), and in the entry module.

Each FMU bundles its own copy of the physics (``fmus/models``) and of the slave layer
(``fmus/slaves``) in its resources, under a package name unique to that FMU and to the bundled
content: ``iwm_<model>_<hash>``. pythonfmu FMUs run inside the host's Python and share
``sys.modules``, so two FMUs bundling same-named modules with different contents could load each
other's code; with content-hashed names, equal names mean equal code.

The bundle keeps the source tree's relative imports working unchanged::

    resources/iwm_pmsmuef_<hash>_fmu.py      slave module named in slavemodule.txt (a shim)
    resources/iwm_pmsmuef_<hash>/__init__.py imports the rest from a stable copy (fmus/bundle.py)
    resources/iwm_pmsmuef_<hash>/models/     copy of fmus/models
    resources/iwm_pmsmuef_<hash>/slaves/     the slave layer (SLAVE_LAYER) and this FMU's slave module
    resources/requirements.txt               what the host Python needs (``pythonfmu deploy``)
    resources/pythonfmu/                     pythonfmu's runtime (added by pythonfmu)

At load, the bundle's ``__init__.py`` copies the package once to a per-user folder named by the
same hash and imports every submodule from there (:mod:`fmus.bundle`), so Python's bytecode and
numba's compiled kernels are cached once per machine, not rebuilt in every temporary extraction.
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "FMI_VERSIONS",
    "FMUS",
    "SLAVE_LAYER",
    "FmuSpec",
    "build_fmu",
    "build_all",
    "bundle_name",
    "fmu_path",
]

HERE = Path(__file__).resolve().parent
# numba (and its llvmlite) compile the physics; without them the FMUs run as plain Python (slower)
REQUIREMENTS = "numpy>=1.26\nscipy>=1.11\nosqp>=1.0\ndaqp>=0.11,<0.12\nnumba>=0.60\nllvmlite>=0.43\n"
# fmus/slaves modules every slave needs (base.py imports the others), bundled into every FMU
SLAVE_LAYER = ("base", "description", "fmi", "standard", "state", "units", "variables")
FMI_VERSIONS = ("2.0", "3.0")
FMI3_FOLDER = "fmi3"  # <out>/fmi3/<Name>.fmu

# pythonfmu 0.7.0's fmi2Instantiate re-executes this file with the module's globals and then
# releases one reference to those globals that it never took. A module whose globals nothing
# else holds is freed by the second instantiation (a crash). Each execution of this file
# therefore adds the one reference that the call will take away — as a bare reference count,
# not held by any object: a container holding the extra references (as an earlier version did)
# would give them back when the interpreter clears it at exit, more releases than were taken.
# (That was not the cause of the abort at exit seen in a few processes in 100: that is
# pythonfmu's exit-time finalizePythonInterpreter using freed memory, which the native layer
# prevents: docs/design.md, "The native layer".)
SHIM = '''"""FMU entry module of {model} (built by iwm-cosim fmus/build.py)."""
import ctypes as _ctypes

from {package}.slaves.{module} import {cls}  # noqa: F401

_ctypes.pythonapi.Py_IncRef.argtypes = [_ctypes.py_object]
_ctypes.pythonapi.Py_IncRef(globals())
'''

# FMI 3.0: pythonfmu3 imports the module once (no re-execution, no extra release) and finds the
# slave class by a regular expression over this file, which wants a class line naming Fmi3Slave
SHIM_3 = '''"""FMU entry module of {model} (FMI 3.0; built by iwm-cosim fmus/build.py)."""
from pythonfmu3 import Fmi3Slave

from {package}.slaves.{module} import {cls} as _Slave


class {cls}(_Slave, Fmi3Slave):
    """{model} as an FMI 3.0 co-simulation slave (its slave layer serves FMI 3.0)."""
'''

STANDARD = '''"""The FMI standard this copy of the slave layer serves (written by fmus/build.py)."""

FMI_VERSION = "{version}"
'''

# The bundle's package __init__: everything else is imported from the stable per-user copy.
BUNDLE_INIT = '''"""iwm-cosim physics and slave bundled in an FMU (built by fmus/build.py)."""
from . import bundle as _bundle

__path__[:] = _bundle.relocate(__name__, list(__path__))
'''


@dataclass(frozen=True)
class FmuSpec:
    """One FMU: its model name and the slave module/class.

    The slave module lives in ``fmus/slaves`` unless ``source_dir`` names another folder (test
    fixtures); it is bundled next to ``base.py``, so it imports the base relatively either way.
    """

    model_name: str
    module: str
    cls: str
    source_dir: Path | None = None
    shared: tuple[str, ...] = ()  # further fmus/slaves modules the slave imports (e.g. "controller")

    @property
    def source(self) -> Path:
        return (self.source_dir or HERE / "slaves") / f"{self.module}.py"


FMUS: dict[str, FmuSpec] = {
    s.model_name: s
    for s in (
        FmuSpec("PmsmUef", "pmsm_uef", "PmsmUef"),
        FmuSpec("DpccDrive", "dpcc_drive", "DpccDrive"),
        FmuSpec("VehicleRoad", "vehicle_road", "VehicleRoad"),
        FmuSpec("DmpcController", "dmpc_controller", "DmpcController", shared=("controller",)),
        FmuSpec("PidController", "pid_controller", "PidController", shared=("controller",)),
    )
}


def available() -> list[FmuSpec]:
    """The FMUs whose slave module exists in this source tree."""
    return [s for s in FMUS.values() if s.source.exists()]


def _bundle_files(spec: FmuSpec, fmi_version: str = "2.0") -> dict[str, Path | str]:
    """Relative path inside the bundled package -> source file (or the text of a generated one)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r} is not one of {FMI_VERSIONS}")
    files: dict[str, Path | str] = {"__init__.py": BUNDLE_INIT, "bundle.py": HERE / "bundle.py"}
    files["slaves/__init__.py"] = HERE / "slaves" / "__init__.py"
    for name in (*SLAVE_LAYER, *spec.shared):
        files[f"slaves/{name}.py"] = HERE / "slaves" / f"{name}.py"
    if fmi_version != "2.0":  # (the source tree's copy names 2.0)
        files["slaves/standard.py"] = STANDARD.format(version=fmi_version)
    files[f"slaves/{spec.module}.py"] = spec.source
    for src in sorted((HERE / "models").rglob("*.py")):
        files[f"models/{src.relative_to(HERE / 'models').as_posix()}"] = src
    return files


def bundle_name(spec: FmuSpec, fmi_version: str = "2.0") -> str:
    """The unique package name the FMU's code is bundled under."""
    digest = hashlib.sha256()
    for rel, src in sorted(_bundle_files(spec, fmi_version).items()):
        digest.update(rel.encode())
        digest.update(src.encode() if isinstance(src, str) else src.read_bytes())
    return f"iwm_{spec.model_name.lower()}_{digest.hexdigest()[:10]}"


def fmu_path(out: Path, name: str, fmi_version: str = "2.0") -> Path:
    """Where :func:`build_all` puts FMU ``name`` of ``fmi_version`` under ``out``."""
    return _folder(out, fmi_version) / f"{name}.fmu"


def _folder(out: Path, fmi_version: str) -> Path:
    return Path(out) if fmi_version == "2.0" else Path(out) / FMI3_FOLDER


def build_fmu(spec: FmuSpec, out: Path, layer: Path | None = None, fmi_version: str = "2.0") -> Path:
    """Build ``out/<model_name>.fmu`` (FMI ``fmi_version``) and return its path.

    pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) builds it; then the native layer
    (:mod:`fmus.native`, compiled here unless ``layer`` names a compiled one, for the same
    standard) goes in front of the runtime's Linux binary."""
    if fmi_version == "3.0":
        from pythonfmu3 import FmuBuilder
    else:
        from pythonfmu import FmuBuilder

    from . import native

    runtime = FmuBuilder.__module__.split(".")[0]
    if not FmuBuilder.has_binary():
        # An FMU loaded in this process put its bundled (binary-less) copy of pythonfmu first.
        raise RuntimeError(
            f"{runtime} was imported from {Path(sys.modules[runtime].__file__).parent}, "
            "which has no FMU binaries (an FMU's bundled copy?); build FMUs in a fresh process"
        )
    out.mkdir(parents=True, exist_ok=True)
    package = bundle_name(spec, fmi_version)
    with tempfile.TemporaryDirectory(prefix="iwm_build_") as tmp:
        tmp = Path(tmp)
        pkg = tmp / package
        for rel, src in _bundle_files(spec, fmi_version).items():
            dst = pkg / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(src, str):
                dst.write_text(src)
            else:
                shutil.copy2(src, dst)
        shim = tmp / f"{package}_fmu.py"
        shim.write_text(
            (SHIM_3 if fmi_version == "3.0" else SHIM).format(
                model=spec.model_name, package=package, module=spec.module, cls=spec.cls
            )
        )
        req = tmp / "requirements.txt"
        req.write_text(REQUIREMENTS)
        sys.path.insert(0, str(tmp))
        try:
            # (pythonfmu takes the file to write, pythonfmu3 the folder to write <model>.fmu in)
            dest = out if fmi_version == "3.0" else out / f"{spec.model_name}.fmu"
            path = FmuBuilder.build_FMU(shim, dest=dest, project_files=[pkg, req])
        finally:
            sys.path.remove(str(tmp))
            for name in [m for m in sys.modules if m == package or m.startswith(package + ".")]:
                del sys.modules[name]
            sys.modules.pop(shim.stem, None)
        native.install(Path(path), layer or native.compile_layer(tmp / "native", fmi_version=fmi_version))
    return Path(path)


def build_all(
    out: Path, names: list[str] | None = None, versions: tuple[str, ...] = FMI_VERSIONS
) -> list[Path]:
    """Build the named FMUs (default: every FMU whose slave exists) for each FMI version, at
    :func:`fmu_path`."""
    if names:
        unknown = [n for n in names if n not in FMUS]
        if unknown:
            raise SystemExit(f"unknown FMU {unknown}; known: {sorted(FMUS)}")
        specs = [FMUS[n] for n in names]
    else:
        specs = available()
    from . import native

    built = []
    with tempfile.TemporaryDirectory(prefix="iwm_native_") as tmp:
        for version in versions:
            layer = native.compile_layer(Path(tmp), fmi_version=version)
            built += [build_fmu(s, _folder(out, version), layer, version) for s in specs]
    return built


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmus.build", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"FMUs to build (default: all of {sorted(FMUS)} present)")
    parser.add_argument("--out", default="build/fmus", help="output folder (default: build/fmus)")
    parser.add_argument(
        "--fmi",
        choices=("2", "3"),
        action="append",
        help="build for this FMI version only (2: <out>/<Name>.fmu, 3: <out>/fmi3/<Name>.fmu; "
        "default: both; may be repeated)",
    )
    args = parser.parse_args(argv)
    versions = tuple(f"{v}.0" for v in dict.fromkeys(args.fmi)) if args.fmi else FMI_VERSIONS
    for path in build_all(Path(args.out), args.names, versions):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
