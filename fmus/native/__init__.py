"""iwm-cosim's native FMI layer: compile it, and put it in front of pythonfmu's binary in an FMU.

pythonfmu 0.7.0's binary leaves the Python C API to the host process, decodes only ``%20`` of the
resource URI and frees its interpreter state twice at exit. The layer (``*.c`` here, built with
the system C compiler against fmpy's FMI 2.0 headers) becomes ``binaries/linux64/<id>.so``;
pythonfmu's binary stays beside it as ``libpythonfmu-export.so``; ``resources/iwm_native/``
holds ``python.txt`` (the building Python, written by ``pyinfo.py``) and ``pyinfo.py`` itself,
which the layer runs when ``IWM_COSIM_PYTHON`` names another Python. docs/design.md, section
"Native layer", says what it does and why.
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
    "PYTHON_ENV",
    "CFLAGS",
    "fmi2_headers",
    "compiler",
    "compile_layer",
    "install",
    "record",
]

HERE = Path(__file__).resolve().parent
SOURCES = sorted(HERE.glob("*.c"))
PYINFO = HERE / "pyinfo.py"
BACKEND = "libpythonfmu-export.so"  # pythonfmu's binary, renamed, next to the layer
PYTHON_ENV = "IWM_COSIM_PYTHON"
PLATFORM = "linux64"
# hidden visibility: only the fmi2 functions (FMI2_Export) leave the library; -Bsymbolic: its own
# calls never bind to another FMU's same-named functions in a host that loads with RTLD_GLOBAL
CFLAGS = ["-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall", "-Wextra", "-Werror", "-fvisibility=hidden"]
LDFLAGS = ["-Wl,-Bsymbolic", "-ldl", "-lpthread"]


def fmi2_headers() -> Path:
    """The FMI 2.0 headers' folder, from the installed fmpy (not copied into this repository)."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise RuntimeError(f"fmpy {fmpy.__version__} at {folder.parent} has no c-code/fmi2Functions.h")
    return folder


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


def compile_layer(out: Path, extra_flags: list[str] = ()) -> Path:
    """Compile the layer into ``out`` (a file named for its sources and flags) and return its path."""
    cmd = [*compiler(), *CFLAGS, *extra_flags, f"-I{fmi2_headers()}", f"-I{HERE}"]
    digest = hashlib.sha256(" ".join(cmd).encode())
    for src in SOURCES + sorted(HERE.glob("*.h")):
        digest.update(src.read_bytes())
    target = Path(out) / f"iwm_native_{digest.hexdigest()[:12]}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(f".{os.getpid()}.tmp")
        proc = subprocess.run(
            [*cmd, "-o", str(tmp), *map(str, SOURCES), *LDFLAGS], capture_output=True, text=True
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
    """Rewrite ``fmu`` in place: ``layer`` as its Linux binary, pythonfmu's binary beside it, and the
    Python record in ``resources/iwm_native``. Other platforms' binaries are left as pythonfmu made
    them."""
    fmu = Path(fmu)
    from fmpy import read_model_description

    ident = read_model_description(str(fmu)).coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as zf:
        entries = {info.filename: (info, zf.read(info)) for info in zf.infolist()}
    binary = f"binaries/{PLATFORM}/{ident}.so"
    if binary not in entries:
        raise RuntimeError(
            f"{fmu}: no {binary} (pythonfmu's Linux binary) to put the native layer in front of"
        )
    info, data = entries.pop(binary)
    added = {
        f"binaries/{PLATFORM}/{BACKEND}": data,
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
