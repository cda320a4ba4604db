"""Build the iwm-cosim FMUs (``python -m fmus.build [--out build/fmus] [NAME ...]``).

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

__all__ = ["FMUS", "SLAVE_LAYER", "FmuSpec", "build_fmu", "build_all", "bundle_name"]

HERE = Path(__file__).resolve().parent
# numba (and its llvmlite) compile the physics; without them the FMUs run as plain Python (slower)
REQUIREMENTS = "numpy>=1.26\nscipy>=1.11\nosqp>=1.0\ndaqp>=0.11,<0.12\nnumba>=0.60\nllvmlite>=0.43\n"
# fmus/slaves modules every slave needs (base.py imports the others), bundled into every FMU
SLAVE_LAYER = ("base", "description", "state", "units", "variables")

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


def _bundle_files(spec: FmuSpec) -> dict[str, Path | str]:
    """Relative path inside the bundled package -> source file (or the text of a generated one)."""
    files: dict[str, Path | str] = {"__init__.py": BUNDLE_INIT, "bundle.py": HERE / "bundle.py"}
    files["slaves/__init__.py"] = HERE / "slaves" / "__init__.py"
    for name in (*SLAVE_LAYER, *spec.shared):
        files[f"slaves/{name}.py"] = HERE / "slaves" / f"{name}.py"
    files[f"slaves/{spec.module}.py"] = spec.source
    for src in sorted((HERE / "models").rglob("*.py")):
        files[f"models/{src.relative_to(HERE / 'models').as_posix()}"] = src
    return files


def bundle_name(spec: FmuSpec) -> str:
    """The unique package name the FMU's code is bundled under."""
    digest = hashlib.sha256()
    for rel, src in sorted(_bundle_files(spec).items()):
        digest.update(rel.encode())
        digest.update(src.encode() if isinstance(src, str) else src.read_bytes())
    return f"iwm_{spec.model_name.lower()}_{digest.hexdigest()[:10]}"


def build_fmu(spec: FmuSpec, out: Path, layer: Path | None = None) -> Path:
    """Build ``out/<model_name>.fmu`` and return its path.

    pythonfmu builds it; then the native layer (:mod:`fmus.native`, compiled here unless ``layer``
    names a compiled one) goes in front of pythonfmu's Linux binary."""
    from pythonfmu import FmuBuilder

    from . import native

    if not FmuBuilder.has_binary():
        # An FMU loaded in this process put its bundled (binary-less) copy of pythonfmu first.
        raise RuntimeError(
            f"pythonfmu was imported from {Path(sys.modules['pythonfmu'].__file__).parent}, "
            "which has no FMU binaries (an FMU's bundled copy?); build FMUs in a fresh process"
        )
    out.mkdir(parents=True, exist_ok=True)
    package = bundle_name(spec)
    with tempfile.TemporaryDirectory(prefix="iwm_build_") as tmp:
        tmp = Path(tmp)
        pkg = tmp / package
        for rel, src in _bundle_files(spec).items():
            dst = pkg / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(src, str):
                dst.write_text(src)
            else:
                shutil.copy2(src, dst)
        shim = tmp / f"{package}_fmu.py"
        shim.write_text(SHIM.format(model=spec.model_name, package=package, module=spec.module, cls=spec.cls))
        req = tmp / "requirements.txt"
        req.write_text(REQUIREMENTS)
        sys.path.insert(0, str(tmp))
        try:
            path = FmuBuilder.build_FMU(shim, dest=out / f"{spec.model_name}.fmu", project_files=[pkg, req])
        finally:
            sys.path.remove(str(tmp))
            for name in [m for m in sys.modules if m == package or m.startswith(package + ".")]:
                del sys.modules[name]
            sys.modules.pop(shim.stem, None)
        native.install(Path(path), layer or native.compile_layer(tmp / "native"))
    return Path(path)


def build_all(out: Path, names: list[str] | None = None) -> list[Path]:
    """Build the named FMUs (default: every FMU whose slave exists)."""
    if names:
        unknown = [n for n in names if n not in FMUS]
        if unknown:
            raise SystemExit(f"unknown FMU {unknown}; known: {sorted(FMUS)}")
        specs = [FMUS[n] for n in names]
    else:
        specs = available()
    from . import native

    with tempfile.TemporaryDirectory(prefix="iwm_native_") as tmp:
        layer = native.compile_layer(Path(tmp))
        return [build_fmu(s, out, layer) for s in specs]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmus.build", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help=f"FMUs to build (default: all of {sorted(FMUS)} present)")
    parser.add_argument("--out", default="build/fmus", help="output folder (default: build/fmus)")
    args = parser.parse_args(argv)
    for path in build_all(Path(args.out), args.names):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
