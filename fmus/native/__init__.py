"""iwm-cosim's native FMI layer: compile it, and put it in front of pythonfmu's (FMI 2.0) or
pythonfmu3's (FMI 3.0) binary in an FMU.

pythonfmu 0.7.0's binary and pythonfmu3 0.3.4's leave the Python C API to the host process,
decode only ``%20`` of the resource location, free their interpreter state twice at exit and drop
errors unless the host asked for them. The layer (``*.c`` here: ``SOURCES[version]``, built with
the system C compiler against fmpy's FMI 2.0 or 3.0 headers) becomes the FMU's Linux binary,
``binaries/linux64/<id>.so`` (FMI 2.0) or ``binaries/x86_64-linux/<id>.so`` (FMI 3.0); the
runtime's binary stays beside it as ``libpythonfmu-export.so``; ``resources/iwm_native/`` holds
``python.txt`` (the building Python, written by ``pyinfo.py``) and ``pyinfo.py`` itself, which the
layer runs when ``IWM_COSIM_PYTHON`` names another Python. docs/design.md, section "Native
layer", says what it does and why.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

__all__ = [
    "SOURCES",
    "BACKEND",
    "PLATFORMS",
    "PYTHON_ENV",
    "CFLAGS",
    "FMI_VERSIONS",
    "fmi_headers",
    "compiler",
    "compile_layer",
    "install",
    "record",
]

HERE = Path(__file__).resolve().parent
FMI_VERSIONS = ("2.0", "3.0")
# The layer's C sources for each FMI version: its functions, and what both versions share
SOURCES = {
    "2.0": [HERE / n for n in ("backend.c", "fmi2.c", "python.c", "uri.c")],
    "3.0": [HERE / n for n in ("backend.c", "fmi3.c", "python.c")],
}
HEADERS = [HERE / "native.h"]
PYINFO = HERE / "pyinfo.py"
BACKEND = "libpythonfmu-export.so"  # the runtime's binary (pythonfmu's or pythonfmu3's), renamed
PYTHON_ENV = "IWM_COSIM_PYTHON"
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}  # the Linux binaries' folder under binaries/
# hidden visibility: only the fmi2 or fmi3 functions (FMI2_Export, FMI3_Export) leave the library;
# -Bsymbolic: its own calls never bind to another FMU's same-named functions in a host that loads
# with RTLD_GLOBAL
CFLAGS = ["-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden"]
LDFLAGS = ["-Wl,-Bsymbolic", "-ldl", "-lpthread"]


def fmi_headers(fmi_version: str = "2.0") -> Path:
    """The FMI ``fmi_version`` headers' folder, from the installed fmpy (not copied into this
    repository)."""
    import fmpy

    header = f"fmi{_major(fmi_version)}Functions.h"
    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / header).is_file():
        raise RuntimeError(f"fmpy {fmpy.__version__} at {folder.parent} has no c-code/{header}")
    return folder


def _major(fmi_version: str) -> str:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version {fmi_version!r} is not one of {FMI_VERSIONS}")
    return fmi_version.split(".")[0]


def compiler() -> list[str]:
    """``$CC`` (may hold flags) or the first of cc/gcc/clang on PATH."""
    cc = (
        shlex.split(os.environ.get("CC", ""))
        or [shutil.which(c) for c in ("cc", "gcc", "clang") if shutil.which(c)][:1]
    )
    if not cc:
        raise RuntimeError(
            "no C compiler: set CC or install cc/gcc (the FMUs' native layer is built from source)"
        )
    return cc


def compile_layer(out: Path, extra_flags: list[str] = (), fmi_version: str = "2.0") -> Path:
    """Compile the FMI ``fmi_version`` layer into ``out`` (a file named for its version, sources
    and flags) and return its path."""
    major = _major(fmi_version)  # (a ValueError for a version the layer does not serve)
    sources = SOURCES[fmi_version]
    cmd = [*compiler(), *CFLAGS, *extra_flags, f"-I{fmi_headers(fmi_version)}", f"-I{HERE}"]
    digest = hashlib.sha256(" ".join([fmi_version, *cmd]).encode())
    for src in sources + HEADERS:
        digest.update(src.name.encode() + b"\0" + src.read_bytes())
    target = Path(out) / f"iwm_native_fmi{major}_{digest.hexdigest()[:12]}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        proc = subprocess.run(
            [*cmd, "-o", str(tmp), *map(str, sources), *LDFLAGS], capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the native FMU layer failed ({' '.join(cmd)}):\n{proc.stderr}")
        tmp.replace(target)
    return target


def record(python: str = sys.executable) -> str:
    """What ``pyinfo.py`` prints for ``python``: the Python an FMU embeds when its host has none."""
    proc = subprocess.run([python, str(PYINFO)], capture_output=True, check=True)
    return proc.stdout.decode("utf-8", "surrogateescape")


def install(fmu: Path, layer: Path, python: str = sys.executable) -> None:
    """Rewrite ``fmu`` in place: ``layer`` (compiled for the FMU's FMI version, which its
    modelDescription.xml gives) as its Linux binary, the runtime's binary beside it, and the Python
    record in ``resources/iwm_native``. Other platforms' binaries are left as pythonfmu or
    pythonfmu3 made them."""
    fmu = Path(fmu)
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    if md.fmiVersion not in PLATFORMS:
        raise RuntimeError(f"{fmu}: FMI {md.fmiVersion}, not one of the native layer's {FMI_VERSIONS}")
    if md.coSimulation is None:
        raise RuntimeError(f"{fmu}: not a co-simulation FMU (the native layer serves co-simulation only)")
    ident, platform = md.coSimulation.modelIdentifier, PLATFORMS[md.fmiVersion]
    runtime = "pythonfmu's" if md.fmiVersion == "2.0" else "pythonfmu3's"
    with zipfile.ZipFile(fmu) as zf:
        entries = {info.filename: (info, zf.read(info)) for info in zf.infolist()}
    binary = f"binaries/{platform}/{ident}.so"
    if binary not in entries:
        raise RuntimeError(f"{fmu}: no {binary} ({runtime} Linux binary) to put the native layer in front of")
    info, data = entries.pop(binary)
    added = {
        f"binaries/{platform}/{BACKEND}": data,
        binary: Path(layer).read_bytes(),
        "resources/iwm_native/pyinfo.py": PYINFO.read_bytes(),
        "resources/iwm_native/python.txt": record(python).encode("utf-8", "surrogateescape"),
    }
    for name, data in added.items():
        new = zipfile.ZipInfo(name, date_time=info.date_time)
        new.compress_type = zipfile.ZIP_DEFLATED
        new.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16  # hosts that keep modes
        entries[name] = (new, data)
    tmp = fmu.with_name(fmu.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in entries.values():
            zf.writestr(info, data)
    tmp.replace(fmu)
