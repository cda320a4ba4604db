"""A host without Python of its own (tests/fixtures/c_host.c, plain C and dlopen): the FMU binaries
that pythonfmu writes leave the Python C API to the process, so such a host must load libpython
first (README, "Using the FMUs in another tool")."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from conftest import built_fmu
from fmpy import read_model_description

HOST_SOURCE = Path(__file__).resolve().parent / "fixtures" / "c_host.c"


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "tests/test_c_host.py needs a C compiler (.ci/run installs gcc where missing)"
    exe = tmp_path_factory.mktemp("c_host") / "c_host"
    subprocess.run([cc, "-O1", "-Wall", "-Werror", "-o", str(exe), str(HOST_SOURCE), "-ldl"], check=True)
    return exe


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory) -> tuple[Path, list[str]]:
    """The VehicleRoad FMU extracted, and the host's arguments up to the step count."""
    fmu = built_fmu("VehicleRoad")
    folder = tmp_path_factory.mktemp("vehicle")
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    md = read_model_description(str(fmu))
    vr = next(v.valueReference for v in md.modelVariables if v.name == "distance")
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    return folder, [str(binary), md.guid, (folder / "resources").as_uri(), str(vr)]


def libpython() -> Path:
    return Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


def run_host(host: Path, args: list[str], env: dict) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(host), *args, "100", "0.001"], capture_output=True, text=True, env=env, timeout=300
    )


@pytest.mark.skipif(
    not sys.platform.startswith("linux"),
    reason="the C host dlopens binaries/linux64/*.so; on other systems the FMUs' binaries are another format",
)
def test_a_c_host_needs_libpython_preloaded(host, vehicle):
    _, args = vehicle
    bare = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH")}
    proc = run_host(host, args, bare)
    assert proc.returncode == 2 and "undefined symbol: _Py" in proc.stderr, proc.stderr[-2000:]
    # With the interpreter's library preloaded and this environment's packages on the path, the
    # FMU instantiates, initialises and steps: 100 ms at 20 m/s (const_20) is 2 m.
    assert libpython().exists(), f"{libpython()}: this Python has no shared libpython"
    site = sysconfig.get_paths()["purelib"]
    proc = run_host(host, args, {**bare, "LD_PRELOAD": str(libpython()), "PYTHONPATH": site})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert float(proc.stdout) == pytest.approx(2.0, rel=1e-3)
