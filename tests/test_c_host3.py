"""The FMI 3.0 FMUs in a host that has no Python of its own (tests/fixtures/c_host3.c: plain C,
dlopen, no LD_PRELOAD, no PYTHONPATH): the native layer (fmus/native/fmi3.c) loads the Python
recorded in the FMU, hands pythonfmu3's binary a resource path it reads right, relays its errors,
answers what pythonfmu3 would abort on, and lets the host free everything and return from main.
The counterpart of tests/test_c_host.py (FMI 2.0), whose inputs and helpers it shares."""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import built_fmu
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave
from test_c_host import (
    FMI_ERROR,
    INPUTS,
    NAMES,
    ODD,
    ODD_NAME,
    STEPS,
    H,
    bare_env,
    compile_c,
    run_host,
    values,
)

from fmus import native

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the native layer is built and tested for Linux x86-64"
)

ROOT = Path(__file__).resolve().parents[1]
HOST_SOURCE = ROOT / "tests" / "fixtures" / "c_host3.c"
FMI3_INCLUDE = f"-I{native.fmi_headers('3.0')}"


def api() -> list[str]:
    """Every function fmi3Functions.h declares (its ``#define fmi3X fmi3FullName(fmi3X)`` lines)."""
    text = (native.fmi_headers("3.0") / "fmi3Functions.h").read_text()
    return re.findall(r"^#define (fmi3\w+)\s+fmi3FullName\(\1\)", text, re.M)


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = compile_c(tmp_path_factory.mktemp("c_host3") / "c_host3", HOST_SOURCE, FMI3_INCLUDE)
    needed = subprocess.run(["readelf", "-d", str(exe)], capture_output=True, text=True).stdout
    assert "NEEDED" in needed and "python" not in needed.lower(), needed
    return exe


class Extracted:
    """An FMI 3.0 FMU unzipped into ``folder``, with what the host needs to run it."""

    def __init__(self, name: str, folder: Path):
        fmu = built_fmu(name, "3.0")
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
        self.name, self.folder, self.md = name, folder, read_model_description(str(fmu))
        assert self.md.fmiVersion == "3.0"
        self.ident = self.md.coSimulation.modelIdentifier
        self.binary = folder / "binaries" / "x86_64-linux" / f"{self.ident}.so"
        self.resources = folder / "resources"
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [
            v.name for v in self.md.modelVariables if v.causality == "output" and v.type == "Float64"
        ]

    def args(self, path: str | None = None, copies: int = 1, gets=None, sets=None) -> list[str]:
        """The host's arguments for this FMU; ``path`` "-" passes NULL as fmuResourcePath."""
        gets = self.outputs if gets is None else gets
        sets = INPUTS.get(self.name, {}) if sets is None else sets
        return [
            str(self.binary),
            self.md.guid,  # (fmpy's name for the instantiationToken)
            str(self.resources) + "/" if path is None else path,
            str(copies),
            ",".join(str(self.vr[n]) for n in gets) or "-",
            ",".join(f"{self.vr[n]}={v!r}" for n, v in sets.items()) or "-",
        ]


def errors(proc) -> list[str]:
    return [ln for ln in proc.stderr.splitlines() if ln.startswith(f"[fmu0_copy0 {FMI_ERROR} ")]


def fmpy_run(x: Extracted) -> dict[int, float]:
    """The same calls as the C host makes, from fmpy's FMU3Slave, in this (Python) process."""
    fmu = FMU3Slave(
        guid=x.md.guid, unzipDirectory=str(x.folder), modelIdentifier=x.ident, instanceName="fmpy"
    )
    fmu.instantiate()
    try:
        sets = INPUTS.get(x.name, {})
        fmu.setFloat64([x.vr[n] for n in sets], list(sets.values()))
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        for k in range(STEPS):
            fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        vrs = [x.vr[n] for n in x.outputs]
        result = dict(zip(vrs, fmu.getFloat64(vrs), strict=True))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return result


@pytest.mark.parametrize("name", NAMES)
def test_each_fmu_runs_1000_steps_in_a_c_host_and_matches_fmpy(host, tmp_path, name):
    """Bit for bit: the C host's process runs the same Python (the recorded one is this one), the
    same code and the same calls in the same order as fmpy here, and "%.17g" round-trips a double,
    so any difference would be the layer's doing (a value or a call altered on its way)."""
    x = Extracted(name, tmp_path / name)
    proc = run_host(host, [x.args()])
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = {vr: v for (_, _, vr), v in values(proc).items()}
    want = fmpy_run(x)
    assert set(got) == set(want) and len(want) == len(x.outputs) > 0
    moved = [vr for vr, v in want.items() if v != 0.0]
    assert len(moved) >= len(want) // 2, f"{name}: most outputs should have left zero, {want}"
    mismatched = {vr: (got[vr], v) for vr, v in want.items() if got[vr] != v}
    assert not mismatched, (name, mismatched)


def path_forms(x: Extracted, tmp_path: Path) -> dict[str, str]:
    """The one resources folder written as the paths a host may pass: FMI 3.0's (a trailing
    '/'), without it, with doubled slashes, and through a folder named "file:" (so that the path
    holds "file://", which pythonfmu3 would cut out)."""
    plain = str(x.resources)
    scheme = tmp_path / "file:"
    scheme.mkdir()
    (scheme / "fmu").symlink_to(x.folder)
    return {
        "trailing_separator": plain + "/",
        "no_trailing_separator": plain,
        "doubled_slashes": plain.replace("/", "//") + "//",
        "file_scheme_in_the_path": f"{scheme}//fmu/resources/",
    }


def test_resource_paths_with_reserved_and_non_ascii_characters(host, tmp_path):
    x = Extracted("VehicleRoad", tmp_path / ODD / "fmu")
    forms = path_forms(x, tmp_path)
    assert "%20" in forms["trailing_separator"] and "é" in forms["trailing_separator"]
    assert "file://" in forms["file_scheme_in_the_path"]
    results = {}
    for form, path in forms.items():
        proc = run_host(host, [x.args(path=path, gets=["distance"], sets={})], steps=100)
        assert proc.returncode == 0, (form, path, proc.stderr[-2000:])
        results[form] = values(proc)[0, 0, x.vr["distance"]]
    # 100 ms at 20 m/s (const_20) is 2 m, whichever way the folder was written
    assert set(results.values()) == {results["trailing_separator"]}
    assert results["trailing_separator"] == pytest.approx(2.0, rel=1e-3)


def test_a_folder_whose_name_is_not_utf8_loads_by_descriptor(host, tmp_path):
    """'caf\\xe9' (Latin-1 é): a path that pythonfmu3 cannot make a Python string of."""
    folder = Path(os.fsdecode(os.fsencode(tmp_path) + b"/caf\xe9"))
    x = Extracted("VehicleRoad", folder / "fmu")
    proc = run_host(host, [x.args(gets=["distance"], sets={})], steps=100)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert values(proc)[0, 0, x.vr["distance"]] == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize(
    "path, message",
    [
        ("-", "no fmuResourcePath was given"),
        ("", "no fmuResourcePath was given"),
        (
            "/no/such/folder/",
            'fmuResourcePath "/no/such/folder/" is not a folder (No such file or directory)',
        ),
        ("{md}", "is not a folder (not a directory)"),
        ("{uri}", "FMI 3.0 takes the folder's path, not a file URI"),
    ],
)
def test_a_resource_path_that_is_no_folder_gives_null_and_one_message(host, tmp_path, path, message):
    x = Extracted("PidController", tmp_path / "fmu")
    path = path.format(md=x.folder / "modelDescription.xml", uri=x.resources.as_uri() + "/")
    proc = run_host(host, [x.args(path=path)], steps=1)
    assert proc.returncode == 4, proc.stderr[-2000:]
    (error,) = errors(proc)
    assert message in error and (path in ("-", "") or f'"{path}"' in error), error


@pytest.mark.parametrize(
    "python, message",
    [
        ("/nonexistent/python3", "IWM_COSIM_PYTHON=/nonexistent/python3 cannot be run: No such file"),
        ("/bin/false", "IWM_COSIM_PYTHON=/bin/false is not a Python that can run"),
    ],
)
def test_a_python_that_is_not_there_gives_null_and_one_message(host, tmp_path, python, message):
    x = Extracted("PidController", tmp_path / "fmu")
    proc = run_host(host, [x.args()], steps=1, env=bare_env(IWM_COSIM_PYTHON=python))
    assert proc.returncode == 4, proc.stderr[-2000:]
    (error,) = errors(proc)
    assert message in error, proc.stderr


def test_a_recorded_libpython_that_is_gone_gives_null_and_says_what_to_set(host, tmp_path):
    x = Extracted("PidController", tmp_path / "fmu")
    record = x.resources / "iwm_native" / "python.txt"
    text = re.sub(r"^libpython=.*$", "libpython=/gone/libpython3.11.so.1.0", record.read_text(), flags=re.M)
    record.write_text(text)
    proc = run_host(host, [x.args()], steps=1)
    assert proc.returncode == 4, proc.stderr[-2000:]
    (error,) = errors(proc)
    assert "no usable Python: cannot load /gone/libpython3.11.so.1.0" in error
    assert "set IWM_COSIM_PYTHON to a Python executable" in error


def test_no_record_and_no_override_gives_null_and_says_what_to_set(host, tmp_path):
    x = Extracted("PidController", tmp_path / "fmu")
    (x.resources / "iwm_native" / "python.txt").unlink()
    proc = run_host(host, [x.args()], steps=1)
    assert proc.returncode == 4, proc.stderr[-2000:]
    (error,) = errors(proc)
    assert "Python record" in error and "cannot be read" in error and "set IWM_COSIM_PYTHON" in error


def test_the_override_runs_the_fmu_with_the_python_it_names(host, tmp_path):
    """IWM_COSIM_PYTHON at this environment's own python: the same numbers as the record gives."""
    x = Extracted("PidController", tmp_path / "fmu")
    (x.resources / "iwm_native" / "python.txt").unlink()  # only the override can work
    proc = run_host(host, [x.args()], steps=100, env=bare_env(IWM_COSIM_PYTHON=sys.executable))
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = run_host(host, [Extracted("PidController", tmp_path / "again").args()], steps=100)
    assert values(proc) == values(record) and len(values(proc)) == len(x.outputs)


def test_a_python_without_the_requirements_gives_null_the_python_reason_and_the_hint(host, tmp_path):
    """A new virtual environment of this Python: the same libpython, but no numpy on its path.
    (pythonfmu3 alone crashes here: it prints the ImportError, clearing it, then uses the NULL
    module. The layer imports the slave module first and stops at its exception.)"""
    bare = tmp_path / "bare-venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    x = Extracted("PidController", tmp_path / "fmu")
    proc = run_host(host, [x.args()], steps=1, env=bare_env(IWM_COSIM_PYTHON=str(bare / "bin" / "python")))
    assert proc.returncode == 4, proc.stderr[-2000:]
    assert "Traceback (most recent call last)" in proc.stderr  # the import's, on stderr
    (error,) = errors(proc)
    assert "the FMU's Python code did not start: importing " in error
    assert "raised ModuleNotFoundError: No module named 'numpy'" in error
    assert error.endswith("; to run it with another Python, set IWM_COSIM_PYTHON to that Python's executable")


def test_a_slave_module_that_does_not_import_gives_null_and_one_message(host, tmp_path):
    """The FMU's own code raising at import (a raise appended to its entry module): the
    exception in one message, no crash."""
    x = Extracted("PidController", tmp_path / "fmu")
    module = (x.resources / "slavemodule.txt").read_text().splitlines()[0]
    entry = x.resources / f"{module}.py"
    entry.write_text(entry.read_text() + "\nraise RuntimeError('broken at 100%s import')\n")
    proc = run_host(host, [x.args()], steps=1)
    assert proc.returncode == 4, proc.stderr[-2000:]
    (error,) = errors(proc)
    assert f"importing {module} raised RuntimeError: broken at 100%s import;" in error, error


def test_the_layer_compiles_warning_free_and_runs_clean_under_addresssanitizer(tmp_path):
    """-Wall -Wextra -Werror (native.CFLAGS) at three optimisation levels (some warnings need
    -O2's analysis, others show only at -O0); then the layer and the host built with ASan and
    UBSan, one FMU instantiated, stepped and freed twice through the /proc/self/fd route."""
    assert {"-Wall", "-Wextra", "-Werror"} <= set(native.CFLAGS)
    for level in ("-O0", "-O3"):
        native.compile_layer(tmp_path / "layer", extra_flags=[level], fmi_version="3.0")
    asan = ["-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all"]
    layer = native.compile_layer(tmp_path / "layer", extra_flags=asan, fmi_version="3.0")
    x = Extracted("PidController", tmp_path / ODD / "fmu")  # '%20': the /proc/self/fd route
    shutil.copy(layer, x.binary)
    exe = compile_c(tmp_path / "c_host3_asan", HOST_SOURCE, FMI3_INCLUDE, *asan)
    env = bare_env(
        ASAN_OPTIONS="detect_leaks=0:abort_on_error=0:exitcode=99",
        UBSAN_OPTIONS="print_stacktrace=1",
        C_HOST_UNSUPPORTED="1",
        C_HOST_CATEGORIES="logStatusError,logAll",
    )
    proc = run_host(exe, [x.args()], steps=20, cycles=2, env=env)
    assert proc.returncode == 0 and "ERROR: AddressSanitizer" not in proc.stderr, proc.stderr[-4000:]
    assert "runtime error" not in proc.stderr, proc.stderr[-4000:]
    assert len(values(proc)) == len(x.outputs)


def test_the_layer_exports_every_fmi3_function_and_nothing_else(tmp_path):
    """All 75 functions of fmi3Functions.h (the host resolves every one before it starts), no
    other symbol; no libpython linked; pythonfmu3's binary beside it."""
    x = Extracted("PidController", tmp_path / "fmu")
    symbols = subprocess.run(
        ["nm", "-D", "--defined-only", str(x.binary)], capture_output=True, text=True, check=True
    ).stdout
    names = {line.split()[-1] for line in symbols.splitlines()}
    declared = set(api())
    assert len(declared) == 75 and names == declared, (sorted(names - declared), sorted(declared - names))
    needed = subprocess.run(["readelf", "-d", str(x.binary)], capture_output=True, text=True).stdout
    assert "python" not in needed.lower()
    backend = x.binary.parent / native.BACKEND
    exported = subprocess.run(
        ["nm", "-D", "--defined-only", str(backend)], capture_output=True, text=True, check=True
    ).stdout
    assert "finalizePythonInterpreter" in exported and "fmi3DoStep" in exported  # pythonfmu3's


def test_what_pythonfmu3_does_not_implement_is_an_error_not_an_abort(host, tmp_path):
    """pythonfmu3 throws a C++ exception out of fmi3GetFloat32 and 29 others (std::terminate in a
    C host), crashes in fmi3GetContinuousStateDerivatives, accepts fmi3SetTime; through the layer
    each is fmi3Error with one message, and so is a get or set whose value count is not its value
    reference count; the run goes on."""
    x = Extracted("PidController", tmp_path / "fmu")
    proc = run_host(host, [x.args()], steps=10, env=bare_env(C_HOST_UNSUPPORTED="1"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    unsupported = (
        "fmi3GetFloat32",
        "fmi3GetClock",
        "fmi3EvaluateDiscreteStates",
        # model exchange (pythonfmu3 segfaults), a mode the FMU does not declare, the independent
        # variable set behind the model's back, a type the FMU has none of
        "fmi3GetContinuousStateDerivatives",
        "fmi3SetTime",
        "fmi3EnterEventMode",
        "fmi3UpdateDiscreteStates",
        "fmi3GetInt64",
    )
    for function in unsupported:
        assert f"unsupported {function} status {FMI_ERROR}" in proc.stderr.splitlines()
        line = f"[fmu0_copy0 {FMI_ERROR} logStatusError] {function} is not supported by this FMU"
        assert sum(ln.startswith(line) for ln in proc.stderr.splitlines()) == 1, proc.stderr[-2000:]
    mismatches = (("fmi3GetFloat64", "2 values for 1 value"), ("fmi3SetFloat64", "1 values for 2 value"))
    for function, text in mismatches:
        assert f"mismatch {function} status {FMI_ERROR}" in proc.stderr.splitlines()
        line = f"[fmu0_copy0 {FMI_ERROR} logStatusError] {function}: {text}"
        assert sum(ln.startswith(line) for ln in proc.stderr.splitlines()) == 1, proc.stderr[-2000:]
    assert len(values(proc)) == len(x.outputs)


def test_model_exchange_and_scheduled_execution_give_null_and_one_message(tmp_path):
    x = Extracted("PidController", tmp_path / "fmu")
    lib = ctypes.CDLL(str(x.binary))
    seen = []
    logger_type = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
    logger = logger_type(lambda env, status, category, message: seen.append((status, message.decode())))
    token, path = x.md.guid.encode(), (str(x.resources) + "/").encode()
    me = lib.fmi3InstantiateModelExchange
    me.restype = ctypes.c_void_p
    me.argtypes = [ctypes.c_char_p] * 3 + [ctypes.c_bool] * 2 + [ctypes.c_void_p, logger_type]
    assert me(b"me", token, path, False, False, None, logger) is None
    se = lib.fmi3InstantiateScheduledExecution
    se.restype = ctypes.c_void_p
    se.argtypes = (
        [ctypes.c_char_p] * 3 + [ctypes.c_bool] * 2 + [ctypes.c_void_p, logger_type] + [ctypes.c_void_p] * 3
    )
    assert se(b"se", token, path, False, False, None, logger, None, None, None) is None
    assert (
        seen
        == [
            (FMI_ERROR, "this FMU is for co-simulation only: instantiate it with fmi3InstantiateCoSimulation")
        ]
        * 2
    )


def test_100_cycles_two_fmus_four_instances_of_one_memory_flat(host, tmp_path):
    vehicle = Extracted("VehicleRoad", tmp_path / "vehicle")
    pid = Extracted("PidController", tmp_path / "pid")
    proc = run_host(
        host,
        [vehicle.args(copies=4, gets=["distance"], sets={}), pid.args(gets=["f_act_fl"])],
        steps=10,
        cycles=100,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    rss = [int(m) for m in re.findall(r"^cycle \d+ rss_kib (\d+)$", proc.stderr, re.M)]
    assert len(rss) == 100
    # (as in test_c_host.py: a leaked instance per cycle would lift the second half's peak)
    assert max(rss[50:]) <= max(rss[:50]) + 16 * 1024, rss
    got = values(proc)
    distances = [got[0, k, vehicle.vr["distance"]] for k in range(4)]
    assert len(set(distances)) == 1 and distances[0] == pytest.approx(0.2, rel=1e-3)  # 10 ms at 20 m/s
    assert (1, 0, pid.vr["f_act_fl"]) in got


def test_python_processes_that_ran_every_fmu_exit_normally():
    """fmpy in a plain Python process, no os._exit: the interpreter's and the libraries' exit
    handlers run, five processes in a row, with nothing on stderr."""
    code = (
        "import sys\nfrom fmpy import simulate_fmu\n"
        "for fmu in sys.argv[1:]:\n    simulate_fmu(fmu, stop_time=0.01)\nprint('done')\n"
    )
    fmus = [str(built_fmu(n, "3.0")) for n in NAMES]
    for _ in range(5):
        proc = subprocess.run(
            [sys.executable, "-c", code, *fmus], capture_output=True, text=True, timeout=600
        )
        assert proc.returncode == 0 and proc.stdout.split()[-1] == "done", proc.stderr[-2000:]
        assert proc.stderr == ""


def test_a_host_that_leaves_its_instances_alive_still_exits_normally(host, tmp_path):
    """No fmi3FreeInstance before main returns (C), nor freeInstance before Python exits."""
    vehicle, uef = Extracted("VehicleRoad", tmp_path / "vehicle"), Extracted("PmsmUef", tmp_path / "uef")
    proc = run_host(
        host, [vehicle.args(copies=2, gets=["distance"], sets={}), uef.args()], steps=10, cycles=-2
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(values(proc)) == 2 + len(uef.outputs)
    code = (
        "import sys\nfrom fmpy import read_model_description\nfrom fmpy.fmi3 import FMU3Slave\n"
        "md = read_model_description(sys.argv[1])\n"
        "fmu = FMU3Slave(guid=md.guid, unzipDirectory=sys.argv[1], modelIdentifier='VehicleRoad',\n"
        "                instanceName='v')\n"
        "fmu.instantiate(); fmu.enterInitializationMode(); fmu.exitInitializationMode()\n"
        "fmu.doStep(0.0, 1e-3)\nprint('left alive')\n"
    )
    for _ in range(3):
        proc = subprocess.run(
            [sys.executable, "-c", code, str(vehicle.folder)], capture_output=True, text=True
        )
        assert proc.returncode == 0 and "left alive" in proc.stdout, proc.stderr[-2000:]
        assert proc.stderr == ""


@pytest.mark.parametrize(
    "logging",
    [
        {},
        {"C_HOST_LOGGING": "1"},
        {"C_HOST_CATEGORIES": "logAll"},
        {"C_HOST_CATEGORIES": "logEvents"},
        {"C_HOST_LOGGING": "1", "C_HOST_CATEGORIES": "logStatusWarning"},
    ],
)
def test_errors_reach_the_host_however_it_set_logging_with_percent_signs_as_they_are(host, tmp_path, logging):
    """pythonfmu3's binary drops errors outside the categories set (logEvents, logStatusWarning
    here); the layer's relay passes them on, their text as it is."""
    x = Extracted("PidController", tmp_path / "fmu")
    env = bare_env(C_HOST_NAME_PREFIX=ODD_NAME, **logging)
    proc = run_host(host, [x.args(sets={"zc": math.nan})], steps=2, env=env)
    assert proc.returncode == 3, proc.stderr[-2000:]  # the step fails: the input was not finite
    name = f"{ODD_NAME}fmu0_copy0"
    text = f"{name} (PidController): input 'zc' set to nan, not a finite number"
    line = f"[{name} {FMI_ERROR} logStatusError] {text}"
    assert line in proc.stderr.splitlines(), proc.stderr[-2000:]


@pytest.mark.parametrize(
    "env, shown",
    [
        ({}, {"a warning"}),
        ({"C_HOST_LOGGING": "1"}, {"a warning", "ok in logEvents", "ok in logAll"}),
        ({"C_HOST_LOGGING": "1", "C_HOST_CATEGORIES": "logEvents"}, {"a warning", "ok in logEvents"}),
        ({"C_HOST_CATEGORIES": "logEvents,logAll"}, {"a warning"}),
    ],
)
def test_the_relay_passes_warnings_always_the_rest_as_the_host_asked(host, tmp_path, env, shown):
    """Behind the layer, a stand-in for pythonfmu3's binary (tests/fixtures/fake_backend3.c) that
    logs one message of each kind per step and, like pythonfmu3, sets no fmi3DoStep flag: the
    host sees what its loggingOn and categories ask for, warnings and errors always, and flags
    that the layer cleared; the backend always gets logging on, all categories."""
    x = Extracted("PidController", tmp_path / "fmu")
    compile_c(
        x.binary.parent / native.BACKEND, ROOT / "tests" / "fixtures" / "fake_backend3.c", "-shared", "-fPIC"
    )
    proc = run_host(host, [x.args(gets=[], sets={})], steps=1, env=bare_env(**env))
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("[fmu0_copy0 ")]
    assert "[fmu0_copy0 1 logStatusWarning] backend got loggingOn=1" in lines
    if "C_HOST_CATEGORIES" in env:
        assert "[fmu0_copy0 1 logStatusWarning] backend got debug logging on=1 n=0" in lines
    step = {ln.split("] ", 1)[1] for ln in lines if "backend got" not in ln}
    expected = {"a warning": "a warning with 100%s%n in it", "ok in logEvents": "ok in logEvents"}
    assert step == {expected.get(s, s) for s in shown}
