"""Two other co-simulation engines driven from C programs through their C APIs, with no Python of
the host's own: libcosim's libcosimc.so (from the libcosimpy wheel, tests/fixtures/libcosimc_host.c)
and Ecos's libecosc.so (from the ecospy wheel, tests/fixtures/libecosc_host.c), on an archive
written by ``iwm-cosim export``.

The hosts run with neither ``LD_PRELOAD`` nor ``PYTHONPATH`` (nor ``LD_LIBRARY_PATH``), and
neither executable links libpython (its whole ``ldd`` closure is asserted): the FMUs' binaries
bring the interpreter up themselves. Each host's rows are compared with the same engine's
Python-hosted run of the same archive (libcosimpy / ecospy, tests/tool_runs.py in its own
process, as tests/test_tools.py runs them): the same library, the same archive, the same calls
in the same order and the same FMU code; only the host process differs, so the numbers must be
the same, bit for bit (what the assertions require).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import ecospy  # noqa: F401 - the test extra has both engines: a missing one fails here, it is not skipped
import libcosimpy  # noqa: F401
import numpy as np
import pytest
from conftest import SSP_DIR
from test_tools import tool
from tool_runs import SIGNALS

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"),
    reason="the hosts link the wheels' Linux libraries (libcosimc.so, libecosc.so, libtbb.so.12)",
)

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures"
SITE = Path(sysconfig.get_paths()["purelib"])
LIBCOSIMC_DIR = SITE / "libcosimpy" / "libcosimc"  # libcosimc.so
ECOS_DIR = SITE / "ecospy" / "binaries"  # libecosc.so
TBB = Path(sys.prefix) / "lib" / "libtbb.so.12"  # from the `tbb` wheel; libecosc.so needs it
STOP, STEP = 1.0, 1e-3  # s
ROWS = round(STOP / STEP)
# the perturbed case of tests/test_tools.py, so that an engine that dropped a binding would show
VARIANT, SCENARIO, OVERRIDES = "SystemStructure", "const_10", ["vehicle.m_c=900"]
PARAMETER_SET = "export"  # what Ecos must be told to apply (orchestrator.core.export.PARAMETER_SET)
# the versions the hosts' declarations were checked against (the hosts print them on stderr)
LIBCOSIMC_VERSION = "libcosimc 0.11.2 (libcosim 0.11.2)"
ECOS_VERSION = "libecosc 0.7.2"
CFLAGS = ["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror"]
LINK = {
    # libcosimc.so's own dependencies are system libraries
    "libcosimc_host": ["-L", str(LIBCOSIMC_DIR), "-lcosimc", f"-Wl,-rpath,{LIBCOSIMC_DIR}"],
    # libecosc.so's RUNPATH ($ORIGIN) has no libtbb.so.12: the host needs it itself, found by an
    # RPATH (not RUNPATH: RPATH comes before LD_LIBRARY_PATH) to the environment's lib folder;
    # the linker then resolves libecosc.so's dependency by soname to the copy already loaded.
    "libecosc_host": [
        "-L",
        str(ECOS_DIR),
        "-lecosc",
        "-Wl,--no-as-needed",
        f"-L{TBB.parent}",
        f"-l:{TBB.name}",
        "-Wl,--as-needed",
        "-Wl,--disable-new-dtags",
        f"-Wl,-rpath,{ECOS_DIR}",
        f"-Wl,-rpath,{TBB.parent}",
    ],
}
STRIPPED = ("LD_PRELOAD", "PYTHONPATH", "LD_LIBRARY_PATH", "PYTHONHOME")


def bare_env(**extra: str) -> dict[str, str]:
    """This process's environment without anything that would put Python or libraries into the
    host from outside."""
    env = {k: v for k, v in os.environ.items() if k not in STRIPPED}
    env.update(extra)
    return env


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "tests/test_engine_c_hosts.py needs a C compiler (.ci/run installs gcc where missing)"
    folder = tmp_path_factory.mktemp("engine_c_hosts")
    out = {}
    for name, link in LINK.items():
        exe = folder / name
        cmd = [cc, *CFLAGS, "-o", str(exe), str(FIXTURES / f"{name}.c"), *link, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0 and not proc.stderr, (cmd, proc.stderr)  # warnings are errors
        out[name] = exe
    return out


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    """The exported archive, once: every value in component-level parameter sets named "export"."""
    from orchestrator.core.export import PARAMETER_SET as exported_set
    from orchestrator.core.export import export
    from orchestrator.study.scenario_run import ScenarioRun

    assert exported_set == PARAMETER_SET
    ssp = SSP_DIR / "IwmEv.ssp"
    assert ssp.exists(), "run `make ssp`"
    out = tmp_path_factory.mktemp("engine_c_hosts_ssp") / "exported.ssp"
    return Path(export(ScenarioRun(ssp, variant=VARIANT, scenario=SCENARIO, overrides=OVERRIDES), out)["out"])


def fmu_binaries(archive: Path) -> list[str]:
    """The linux64 members of the archive's FMUs (said when a host cannot load them)."""
    found = []
    with zipfile.ZipFile(archive) as zf:
        for member in (m for m in zf.namelist() if m.endswith(".fmu")):
            with zipfile.ZipFile(zf.open(member)) as fmu:
                found += [f"{member}:{n}" for n in fmu.namelist() if n.startswith("binaries/linux64/")]
    return sorted(found)


def run_host(exe: Path, args: list[str], env: dict | None = None) -> subprocess.CompletedProcess:
    env = bare_env() if env is None else env
    assert not set(STRIPPED) & set(env)
    return subprocess.run([str(exe), *args], capture_output=True, text=True, env=env, timeout=600)


def host_rows(exe: Path, args: list[str], archive: Path) -> tuple[np.ndarray, str]:
    """Runs a host to STOP: its rows (time, SIGNALS...) and stderr, once exit 0 is asserted."""
    proc = run_host(exe, args)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-3000:], fmu_binaries(archive))
    rows = np.loadtxt(proc.stdout.splitlines(), ndmin=2)
    assert rows.shape == (ROWS, 1 + len(SIGNALS)), rows.shape
    assert np.isfinite(rows).all()
    assert np.abs(rows[:, 0] - STEP * np.arange(1, ROWS + 1)).max() < 1e-12  # row k: time k·STEP
    return rows, proc.stderr


def python_rows(engine: str, archive: Path, tmp_path: Path, **kwargs) -> np.ndarray:
    """The same engine from Python (tests/tool_runs.py, in its own process, as test_tools runs it)."""
    proc = tool(engine, archive, STOP, tmp_path, **kwargs)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.result.shape == (ROWS, len(SIGNALS)), proc.result.shape
    return proc.result


def rel(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Per signal: max |a − b| over the run, divided by max |b| (as tests/test_tools.py)."""
    scale = np.abs(b).max(axis=0)
    assert (scale > 0).all()
    return dict(zip(SIGNALS, (np.abs(a - b).max(axis=0) / scale).tolist(), strict=True))


def closure(exe: Path) -> dict[str, str]:
    """``ldd``: every shared library the executable loads at start, soname -> resolved path."""
    proc = subprocess.run(["ldd", str(exe)], capture_output=True, text=True, env=bare_env(), timeout=60)
    assert proc.returncode == 0, proc.stderr
    libs = {}
    for line in proc.stdout.splitlines():
        name, _, where = line.strip().partition(" => ")
        libs[name.split()[0]] = where.split(" (")[0]
    assert "not found" not in proc.stdout, proc.stdout
    return libs


def needed(exe: Path) -> list[str]:
    """The executable's DT_NEEDED entries (``readelf -d``)."""
    proc = subprocess.run(["readelf", "-d", str(exe)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return [ln.split("[", 1)[1].rstrip("]") for ln in proc.stdout.splitlines() if "(NEEDED)" in ln]


def test_neither_host_links_libpython_and_each_finds_its_engine_in_the_wheel(hosts):
    for name, exe in hosts.items():
        libs = closure(exe)
        assert not [lib for lib in [*libs, *needed(exe)] if "python" in lib.lower()], (name, libs)
    assert closure(hosts["libcosimc_host"])["libcosimc.so"] == str(LIBCOSIMC_DIR / "libcosimc.so")
    ecos = closure(hosts["libecosc_host"])
    assert ecos["libecosc.so"] == str(ECOS_DIR / "libecosc.so")
    assert ecos["libtbb.so.12"] == str(TBB)
    assert needed(hosts["libecosc_host"])[:2] == ["libecosc.so", "libtbb.so.12"]


def test_libcosim_from_c_gives_libcosimpys_numbers(hosts, archive, tmp_path):
    """cosim_ssp_execution_create on the archive (its step from the OSP annotation, as
    libcosimpy's from_ssp_file), a last-value observer, one cosim_execution_step per row."""
    c, stderr = host_rows(hosts["libcosimc_host"], [str(archive), repr(STOP), repr(STEP), *SIGNALS], archive)
    assert f"libcosimc_host: {LIBCOSIMC_VERSION}" in stderr, stderr[-3000:]
    py = python_rows("libcosim", archive, tmp_path)
    assert np.array_equal(c[:, 1:], py), rel(c[:, 1:], py)


def test_ecos_from_c_with_parameter_set_export_gives_ecospys_numbers(hosts, archive, tmp_path):
    """ecos_simulation_create_from_ssp with the 1 ms step, ecos_simulation_init(sim, 0,
    "export"), one ecos_simulation_step per row, ecos_simulation_get_real("vehicle::az", ...)."""
    args = ["-p", PARAMETER_SET, str(archive), repr(STOP), repr(STEP), *SIGNALS]
    c, stderr = host_rows(hosts["libecosc_host"], args, archive)
    assert f"libecosc_host: {ECOS_VERSION}" in stderr, stderr[-3000:]
    py = python_rows("ecos", archive, tmp_path, parameter_set=PARAMETER_SET)
    assert np.array_equal(c[:, 1:], py), rel(c[:, 1:], py)


def test_the_ecos_host_takes_the_environments_tbb_whatever_ld_library_path_says(hosts, archive, tmp_path):
    """A broken libtbb.so.12 first on LD_LIBRARY_PATH stands in for a system's other copy: the
    host's RPATH is searched before it."""
    decoy = tmp_path / "decoy"
    decoy.mkdir()
    (decoy / "libtbb.so.12").write_bytes(b"not a library")
    proc = subprocess.run(
        [str(hosts["libecosc_host"]), "-p", PARAMETER_SET, str(archive), "0.002", repr(STEP), "vehicle.zc"],
        capture_output=True,
        text=True,
        env=bare_env(LD_LIBRARY_PATH=str(decoy)),
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert len(proc.stdout.splitlines()) == 2


@pytest.mark.parametrize(
    ("host", "call", "reason"),
    [
        ("libcosimc_host", "cosim_ssp_execution_create", "ZIP file error"),
        ("libecosc_host", "ecos_simulation_create_from_ssp", "No such file"),
    ],
)
def test_a_host_names_the_failing_call_and_the_engines_message(hosts, tmp_path, host, call, reason):
    proc = run_host(hosts[host], [str(tmp_path / "missing.ssp"), "0.01", repr(STEP), "vehicle.az"])
    assert proc.returncode == 1 and not proc.stdout, (proc.returncode, proc.stdout[-500:])
    assert f"{host}: {call} failed: {reason}" in proc.stderr and "missing.ssp" in proc.stderr, proc.stderr


def test_a_host_refuses_a_signal_the_archive_does_not_have(hosts, archive):
    args = [str(archive), "0.002", repr(STEP), "vehicle.az", "vehicle.nope"]
    cosim = run_host(hosts["libcosimc_host"], args)
    assert cosim.returncode == 2 and not cosim.stdout, cosim.stderr[-3000:]
    expected = "signal 'vehicle.nope': instance 'vehicle' has no variable 'nope'"
    assert expected in cosim.stderr, cosim.stderr[-3000:]
    ecos = run_host(hosts["libecosc_host"], ["-p", PARAMETER_SET, *args])
    assert ecos.returncode == 1 and not ecos.stdout, ecos.stderr[-3000:]
    expected = "ecos_simulation_get_real (step 1) failed: No real property vehicle::nope found!"
    assert expected in ecos.stderr, ecos.stderr[-3000:]
