"""The FMUs in a host that has no Python of its own (tests/fixtures/c_host.c: plain C, dlopen, no
LD_PRELOAD, no PYTHONPATH): the native layer (fmus/native) loads the Python recorded in the FMU,
decodes any RFC 8089 resource URI, and lets the host free everything and return from main."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from urllib.parse import quote

import pytest
from conftest import built_fmu
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from fmus import native

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="the native layer is built and tested for Linux x86-64"
)

ROOT = Path(__file__).resolve().parents[1]
HOST_SOURCE = ROOT / "tests" / "fixtures" / "c_host.c"
NAMES = ["PmsmUef", "DpccDrive", "VehicleRoad", "DmpcController", "PidController"]
STEPS, H = 1000, 1e-3
# Every character RFC 3986 reserves, '%' (also as a would-be escape) and a non-ASCII letter
ODD = "odd [x]=%#?;()!,+'@&$* é %20%41"
# Inputs that make every output move (the start values are zeros)
INPUTS = {
    "PmsmUef": {"ecc": 2e-4, "i_a": 10.0, "i_b": -5.0, "i_c": -5.0, "theta_e": 0.3},
    "DpccDrive": {"v_ref": 10.0, "vx": 9.5, "omega": 30.0},
    "VehicleRoad": {f"torque_{c}": 20.0 for c in ("fl", "fr", "rl", "rr")},
    "DmpcController": {
        "zc": 0.01,
        "vzc": 0.05,
        "pitch": 0.002,
        "pitch_rate": 0.01,
        "roll": -0.003,
        "roll_rate": 0.02,
    },
}
INPUTS["PidController"] = INPUTS["DmpcController"]
FMI_ERROR = 3


def compile_c(out: Path, source: Path, *flags: str) -> Path:
    """``source`` compiled, warnings as errors, with the compiler the FMUs' native layer is built
    with (``$CC`` or cc/gcc/clang; .ci/run installs gcc where none is)."""
    cmd = [
        *native.compiler(),
        "-O1",
        "-Wall",
        "-Wextra",
        "-Werror",
        *flags,
        "-o",
        str(out),
        str(source),
        "-ldl",
    ]
    subprocess.run(cmd, check=True)
    return out


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    exe = compile_c(tmp_path_factory.mktemp("c_host") / "c_host", HOST_SOURCE)
    needed = subprocess.run(["readelf", "-d", str(exe)], capture_output=True, text=True).stdout
    assert "NEEDED" in needed and "python" not in needed.lower(), needed
    return exe


def bare_env(**extra) -> dict:
    """This environment without anything that would hand the host a Python."""
    drop = ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "IWM_COSIM_PYTHON")
    return {**{k: v for k, v in os.environ.items() if k not in drop}, **extra}


class Extracted:
    """An FMU unzipped into ``folder``, with what the host needs to run it."""

    def __init__(self, name: str, folder: Path):
        fmu = built_fmu(name)
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(folder)
        self.name, self.folder, self.md = name, folder, read_model_description(str(fmu))
        self.binary = folder / "binaries" / "linux64" / f"{self.md.coSimulation.modelIdentifier}.so"
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [
            v.name for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"
        ]

    def args(self, uri: str | None = None, copies: int = 1, gets=None, sets=None) -> list[str]:
        gets = self.outputs if gets is None else gets
        sets = INPUTS.get(self.name, {}) if sets is None else sets
        return [
            str(self.binary),
            self.md.guid,
            uri or (self.folder / "resources").as_uri(),
            str(copies),
            ",".join(str(self.vr[n]) for n in gets) or "-",
            ",".join(f"{self.vr[n]}={v!r}" for n, v in sets.items()) or "-",
        ]


def run_host(
    host: Path, fmus: list[list[str]], steps=STEPS, cycles=1, env=None
) -> subprocess.CompletedProcess:
    args = [str(host), str(steps), repr(H), str(cycles), *[a for f in fmus for a in f]]
    return subprocess.run(args, capture_output=True, text=True, env=env or bare_env(), timeout=600)


def values(proc: subprocess.CompletedProcess) -> dict[tuple[int, int, int], float]:
    """(fmu, copy, vr) -> value from the host's output."""
    out = {}
    for line in proc.stdout.splitlines():
        i, k, vr, v = line.split()
        out[int(i), int(k), int(vr)] = float(v)
    return out


def fmpy_run(x: Extracted) -> dict[int, float]:
    """The same calls as the C host makes, from fmpy, in this (Python) process."""
    fmu = FMU2Slave(
        guid=x.md.guid,
        unzipDirectory=str(x.folder),
        modelIdentifier=x.md.coSimulation.modelIdentifier,
        instanceName="fmpy",
    )
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        sets = INPUTS.get(x.name, {})
        fmu.setReal([x.vr[n] for n in sets], list(sets.values()))
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(STEPS):
            fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        vrs = [x.vr[n] for n in x.outputs]
        result = dict(zip(vrs, fmu.getReal(vrs), strict=True))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return result


@pytest.mark.parametrize("name", NAMES)
def test_each_fmu_runs_1000_steps_in_a_c_host_and_matches_fmpy(host, tmp_path, name):
    x = Extracted(name, tmp_path / name)
    proc = run_host(host, [x.args()])
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = {vr: v for (_, _, vr), v in values(proc).items()}
    want = fmpy_run(x)
    assert set(got) == set(want) and len(want) == len(x.outputs)
    moved = [vr for vr, v in want.items() if v != 0.0]
    assert len(moved) >= len(want) // 2, f"{name}: most outputs should have left zero, {want}"
    for vr, v in want.items():
        assert got[vr] == pytest.approx(v, rel=1e-12, abs=1e-300), (name, vr)


def uri_forms(path: Path) -> dict[str, str]:
    """The one folder written as the file URIs RFC 8089 allows (and a bare path)."""
    raw = os.fsencode(path)
    every = "".join("/" if b == ord("/") else f"%{b:02x}" for b in raw)
    return {
        "pathlib": path.as_uri(),  # file:///... with what must be escaped, escaped
        "no_authority": "file:" + quote(raw),
        "localhost": "file://localhost" + quote(raw),
        "every_byte_escaped": "file://" + every,
        "upper_case_scheme": "FILE://" + quote(raw),
        "bare_path": str(path),
    }


def test_resource_uris_with_reserved_and_non_ascii_characters(host, tmp_path):
    x = Extracted("VehicleRoad", tmp_path / ODD / "fmu")
    resources = x.folder / "resources"
    forms = uri_forms(resources)
    assert "%25" in forms["pathlib"] and "%C3%A9" in forms["pathlib"]  # '%' and 'é' escaped
    results = {}
    for form, uri in forms.items():
        proc = run_host(host, [x.args(uri=uri, gets=["distance"], sets={})], steps=100)
        assert proc.returncode == 0, (form, uri, proc.stderr[-2000:])
        results[form] = values(proc)[0, 0, x.vr["distance"]]
    # 100 ms at 20 m/s (const_20) is 2 m, whichever way the folder was written
    assert set(results.values()) == {results["pathlib"]}
    assert results["pathlib"] == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize(
    "uri, message",
    [
        ("file://elsewhere/tmp/x", "names another host"),
        ("resources", "neither a file URI nor an absolute path"),
        ("file:relative/x", "not absolute"),
        ("file:///a%00b", "%00"),
        ("file:///no/such/folder", "is not a folder"),
    ],
)
def test_a_resource_uri_that_names_no_local_folder_is_refused_in_one_message(host, tmp_path, uri, message):
    x = Extracted("PidController", tmp_path / "fmu")
    proc = run_host(host, [x.args(uri=uri)], steps=1)
    assert proc.returncode == 4, proc.stderr[-2000:]
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith(f"[fmu0_copy0 {FMI_ERROR} ")]
    assert len(errors) == 1 and message in errors[0] and uri in errors[0], proc.stderr


def test_fmpy_extracting_under_a_tmpdir_with_reserved_and_non_ascii_characters(tmp_path):
    odd = tmp_path / ODD
    odd.mkdir()
    code = (
        "import sys, tempfile\nfrom fmpy import simulate_fmu\n"
        "r = simulate_fmu(sys.argv[1], stop_time=0.1, output=['distance'])\n"
        "print(tempfile.gettempdir()); print(repr(float(r['distance'][-1])))\n"
    )
    fmu = str(built_fmu("VehicleRoad"))
    runs = {}
    for label, tmp in (("odd", odd), ("plain", tmp_path)):
        proc = subprocess.run(
            [sys.executable, "-c", code, fmu],
            capture_output=True,
            text=True,
            timeout=600,
            env=bare_env(TMPDIR=str(tmp)),
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        where, value = proc.stdout.splitlines()[-2:]
        assert where == str(tmp)
        runs[label] = float(value)
    assert runs["odd"] == runs["plain"] == pytest.approx(2.0, rel=1e-3)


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
    # A leaked VehicleRoad instance per cycle would add 50 of them to the second half's peak;
    # the allocator's own swings (about 0.1 GB here) have the same peak in both halves.
    assert max(rss[50:]) <= max(rss[:50]) + 16 * 1024, rss
    got = values(proc)
    distances = [got[0, k, vehicle.vr["distance"]] for k in range(4)]
    assert len(set(distances)) == 1 and distances[0] == pytest.approx(0.2, rel=1e-3)  # 10 ms at 20 m/s
    assert (1, 0, pid.vr["f_act_fl"]) in got


def _layer_errors(proc) -> list[str]:
    return [ln for ln in proc.stderr.splitlines() if ln.startswith(f"[fmu0_copy0 {FMI_ERROR} ")]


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
    errors = _layer_errors(proc)
    assert len(errors) == 1 and message in errors[0], proc.stderr


def test_a_recorded_libpython_that_is_gone_gives_null_and_says_what_to_set(host, tmp_path):
    x = Extracted("PidController", tmp_path / "fmu")
    record = x.folder / "resources" / "iwm_native" / "python.txt"
    text = re.sub(r"^libpython=.*$", "libpython=/gone/libpython3.11.so.1.0", record.read_text(), flags=re.M)
    record.write_text(text)
    proc = run_host(host, [x.args()], steps=1)
    assert proc.returncode == 4, proc.stderr[-2000:]
    (error,) = _layer_errors(proc)
    assert "no usable Python: cannot load /gone/libpython3.11.so.1.0" in error
    assert "set IWM_COSIM_PYTHON to a Python executable" in error


def test_the_override_runs_the_fmu_with_the_python_it_names(host, tmp_path):
    """IWM_COSIM_PYTHON at this environment's own python: the same numbers as the record gives."""
    x = Extracted("PidController", tmp_path / "fmu")
    (x.folder / "resources" / "iwm_native" / "python.txt").unlink()  # only the override can work
    proc = run_host(host, [x.args()], steps=100, env=bare_env(IWM_COSIM_PYTHON=sys.executable))
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = run_host(host, [Extracted("PidController", tmp_path / "again").args()], steps=100)
    assert values(proc) == values(record) and len(values(proc)) == 4


def test_a_python_without_the_requirements_gives_null_pythonfmus_reason_and_the_hint(host, tmp_path):
    """A new virtual environment of this Python: the same libpython, but no numpy on its path."""
    bare = tmp_path / "bare-venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True)
    x = Extracted("PidController", tmp_path / "fmu")
    proc = run_host(host, [x.args()], steps=1, env=bare_env(IWM_COSIM_PYTHON=str(bare / "bin" / "python")))
    assert proc.returncode == 4, proc.stderr[-2000:]
    assert "ModuleNotFoundError" in proc.stderr and "numpy" in proc.stderr, proc.stderr[-2000:]
    assert "set IWM_COSIM_PYTHON to that Python's executable" in proc.stderr


def test_the_host_is_python_free_and_the_layer_exports_only_fmi2(tmp_path):
    x = Extracted("PidController", tmp_path / "fmu")
    symbols = subprocess.run(
        ["nm", "-D", "--defined-only", str(x.binary)], capture_output=True, text=True
    ).stdout
    names = {line.split()[-1] for line in symbols.splitlines()}
    assert len(names) == 34 and all(n.startswith("fmi2") for n in names), names  # docs/design.md
    needed = subprocess.run(["readelf", "-d", str(x.binary)], capture_output=True, text=True).stdout
    assert "python" not in needed.lower()
    assert (x.binary.parent / "libpythonfmu-export.so").is_file()


def test_the_layer_compiles_warning_free_and_runs_clean_under_addresssanitizer(tmp_path):
    """The layer and the host built with ASan and UBSan; one FMU instantiated, stepped and freed."""
    asan = ["-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all"]
    layer = native.compile_layer(tmp_path / "layer", extra_flags=asan)
    x = Extracted("PidController", tmp_path / ODD / "fmu")  # '%20': the /proc/self/fd route
    shutil.copy(layer, x.binary)
    exe = compile_c(tmp_path / "c_host_asan", HOST_SOURCE, *asan)
    env = bare_env(
        ASAN_OPTIONS="detect_leaks=0:abort_on_error=0:exitcode=99", UBSAN_OPTIONS="print_stacktrace=1"
    )
    proc = run_host(exe, [x.args(uri=x.folder.joinpath("resources").as_uri())], steps=20, cycles=2, env=env)
    assert proc.returncode == 0 and "ERROR: AddressSanitizer" not in proc.stderr, proc.stderr[-4000:]
    assert "runtime error" not in proc.stderr, proc.stderr[-4000:]


def test_python_processes_that_ran_every_fmu_exit_normally(tmp_path):
    """fmpy in a plain Python process, no os._exit: the interpreter's and the libraries' exit
    handlers run, ten processes in a row (pythonfmu's own binary aborted some)."""
    code = (
        "import sys\nfrom fmpy import simulate_fmu\n"
        "for fmu in sys.argv[1:]:\n    simulate_fmu(fmu, stop_time=0.01)\nprint('done')\n"
    )
    fmus = [str(built_fmu(n)) for n in NAMES]
    for _ in range(10):
        proc = subprocess.run(
            [sys.executable, "-c", code, *fmus], capture_output=True, text=True, timeout=600
        )
        assert proc.returncode == 0 and proc.stdout.split()[-1] == "done", proc.stderr[-2000:]


def test_a_host_that_leaves_its_instances_alive_still_exits_normally(host, tmp_path):
    """No fmi2FreeInstance before main returns (C), nor freeInstance before Python exits."""
    vehicle, uef = Extracted("VehicleRoad", tmp_path / "vehicle"), Extracted("PmsmUef", tmp_path / "uef")
    proc = run_host(
        host, [vehicle.args(copies=2, gets=["distance"], sets={}), uef.args()], steps=10, cycles=-2
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(values(proc)) == 2 + len(uef.outputs)
    code = (
        "import sys\nfrom fmpy import read_model_description\nfrom fmpy.fmi2 import FMU2Slave\n"
        "md = read_model_description(sys.argv[1])\n"
        "fmu = FMU2Slave(guid=md.guid, unzipDirectory=sys.argv[1], modelIdentifier='VehicleRoad',\n"
        "                instanceName='v')\n"
        "fmu.instantiate(); fmu.setupExperiment(startTime=0.0)\n"
        "fmu.enterInitializationMode(); fmu.exitInitializationMode(); fmu.doStep(0.0, 1e-3)\n"
        "print('left alive')\n"
    )
    for _ in range(3):
        proc = subprocess.run(
            [sys.executable, "-c", code, str(vehicle.folder)], capture_output=True, text=True
        )
        assert proc.returncode == 0 and "left alive" in proc.stdout, proc.stderr[-2000:]


ODD_NAME = "100%s%n%d%%-"  # printf directives: a host logger that formatted them would crash


@pytest.mark.parametrize(
    "logging",
    [{}, {"C_HOST_LOGGING": "1"}, {"C_HOST_CATEGORIES": "logAll"}, {"C_HOST_CATEGORIES": "logEvents"}],
)
def test_errors_reach_the_host_however_it_set_logging_with_percent_signs_as_they_are(host, tmp_path, logging):
    """pythonfmu's binary drops errors unless debug logging is on (and in the categories set);
    the layer's relay passes them on, its text as data."""
    x = Extracted("PidController", tmp_path / "fmu")
    env = bare_env(C_HOST_NAME_PREFIX=ODD_NAME, **logging)
    proc = run_host(host, [x.args(sets={"zc": math.nan})], steps=2, env=env)
    assert proc.returncode == 3, proc.stderr[-2000:]  # the step fails: the input was not finite
    name = f"{ODD_NAME}fmu0_copy0"
    text = f"{name} (PidController): input 'zc' set to nan, not a finite number"
    line = f"[{name} {FMI_ERROR} logStatusError] {text}"
    assert line in proc.stderr.splitlines(), proc.stderr[-2000:]


def test_a_folder_whose_name_is_not_utf8_loads_by_descriptor(host, tmp_path):
    """'%E9' (Latin-1 é): a path that pythonfmu cannot make a Python string of."""
    folder = Path(os.fsdecode(os.fsencode(tmp_path) + b"/caf\xe9"))
    x = Extracted("VehicleRoad", folder / "fmu")
    uri = "file://" + quote(os.fsencode(x.folder / "resources"))
    assert "caf%E9/" in uri
    proc = run_host(host, [x.args(uri=uri, gets=["distance"], sets={})], steps=100)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert values(proc)[0, 0, x.vr["distance"]] == pytest.approx(2.0, rel=1e-3)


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
    """Behind the layer, a stand-in for pythonfmu's binary (tests/fixtures/fake_backend.c) that
    logs one message of each kind per step: the host sees what its loggingOn and categories
    ask for, and warnings and errors always; the backend always gets logging on, all categories."""
    x = Extracted("PidController", tmp_path / "fmu")
    compile_c(
        x.binary.parent / "libpythonfmu-export.so",
        ROOT / "tests" / "fixtures" / "fake_backend.c",
        "-shared",
        "-fPIC",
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
