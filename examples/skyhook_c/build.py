"""Build the C skyhook controller (examples/skyhook_c) into an FMU.

From the project folder::

    python -m examples.skyhook_c.build --out build/examples     # or: python examples/skyhook_c/build.py

compiles ``skyhook_controller.c`` with the system C compiler (``$CC``, else ``cc``) against the
FMI 2.0 headers that ship with fmpy (its ``c-code`` folder), warnings as errors, and zips
``modelDescription.xml`` and ``binaries/<platform>/<modelIdentifier><ext>`` into
``OUT/<modelIdentifier>.fmu`` (``SkyhookControllerC.fmu``). Needs nothing but a C compiler and fmpy.
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "skyhook_controller.c"
MODEL_DESCRIPTION = HERE / "modelDescription.xml"
# -std=c99 also keeps GCC from fusing a*b+c into one FMA (ISO mode: -ffp-contract=off), said
# again explicitly: the forces are to be bit-for-bit those of the Python example.
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fvisibility=hidden")


class BuildError(Exception):
    """The FMU cannot be built; the message says why."""


def fmi_headers() -> Path:
    """The folder with fmpy's copy of the FMI 2.0 headers (fmi2Functions.h)."""
    import fmpy

    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise BuildError(f"{folder}: no fmi2Functions.h in this fmpy installation")
    return folder


def compiler() -> list[str]:
    """``$CC`` (split like a shell would) or ``cc``."""
    cc = shlex.split(os.environ.get("CC", "")) or ["cc"]
    if shutil.which(cc[0]) is None:
        raise BuildError(f"no C compiler: {cc[0]!r} is not on PATH (set CC)")
    return cc


def model_identifier() -> str:
    """The co-simulation modelIdentifier of modelDescription.xml, after checking that its guid
    is the one compiled into skyhook_controller.c."""
    root = ElementTree.parse(MODEL_DESCRIPTION).getroot()
    cs = root.find("CoSimulation")
    if cs is None or not cs.get("modelIdentifier"):
        raise BuildError(f"{MODEL_DESCRIPTION}: no CoSimulation modelIdentifier")
    match = re.search(r'#define MODEL_GUID "([^"]*)"', SOURCE.read_text())
    if match is None or match.group(1) != root.get("guid"):
        raise BuildError(
            f"{SOURCE.name}: MODEL_GUID {match.group(1) if match else '(none)'} is not the guid "
            f"{root.get('guid')} of {MODEL_DESCRIPTION.name}"
        )
    return cs.get("modelIdentifier")


def compile_library(dest: str | Path, extra_flags: tuple[str, ...] = ()) -> Path:
    """Compile skyhook_controller.c into the shared library ``dest`` (``extra_flags`` after ours,
    e.g. sanitizers); a warning or error raises :class:`BuildError` with the compiler's output."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    cmd = [*compiler(), *CFLAGS, "-shared", "-fPIC", *extra_flags]
    cmd += ["-I", str(fmi_headers()), "-o", str(dest), str(SOURCE)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{shlex.join(cmd)} failed:\n{proc.stdout}{proc.stderr}")
    return dest


def build(out: str | Path) -> Path:
    """Compile and package; returns the path of ``OUT/<modelIdentifier>.fmu``."""
    import fmpy

    identifier = model_identifier()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fmu = out / f"{identifier}.fmu"
    with tempfile.TemporaryDirectory(prefix="skyhook_c_") as tmp:
        library = compile_library(Path(tmp) / f"{identifier}{fmpy.sharedLibraryExtension}")
        members = {
            "modelDescription.xml": MODEL_DESCRIPTION.read_bytes(),
            f"binaries/{fmpy.platform}/{library.name}": library.read_bytes(),
        }
        partial = fmu.with_name(fmu.name + ".part")
        with zipfile.ZipFile(partial, "w") as zf:  # fixed timestamps: the same input, the same file
            for name, data in members.items():
                info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, data)
        partial.replace(fmu)
    return fmu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="build/examples", help="output folder (default: %(default)s)")
    args = parser.parse_args(argv)
    try:
        fmu = build(args.out)
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(fmu)
    return 0


if __name__ == "__main__":
    sys.exit(main())
