"""The C controller example (examples/skyhook_c): the skyhook law of examples/skyhook as an FMI 2.0
FMU written in C. Built here, validated, held to the Python example's forces, run in the
controller slot of ``iwm-cosim compare``, and put through every exported function under
AddressSanitizer, UndefinedBehaviorSanitizer and valgrind."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from conftest import SSP_DIR, FmuRunner, built_fmu
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
EXAMPLE = ROOT / "examples" / "skyhook_c"
HOST_SOURCE = Path(__file__).resolve().parent / "fixtures" / "skyhook_c_host.c"
GUID = "{182a914f-6a4b-4d29-83ac-9af56de11152}"
SANITIZERS = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", "-g")

_spec = importlib.util.spec_from_file_location("skyhook_c_build", EXAMPLE / "build.py")
build = importlib.util.module_from_spec(_spec)  # examples/skyhook_c/build.py
_spec.loader.exec_module(build)

PARAMS = {"c_sky": 2750.0, "u_max": 1234.5, "a": 1.05, "b": 1.38, "track_front": 1.52, "track_rear": 1.47}
OUTPUTS = [f"f_act_{c}" for c in ("fl", "fr", "rl", "rr")]


@pytest.fixture(scope="module")
def c_fmu(tmp_path_factory) -> Path:
    """Built with the documented command, into a folder of the test's own."""
    out = tmp_path_factory.mktemp("skyhook_c")
    proc = subprocess.run(
        [sys.executable, "-m", "examples.skyhook_c.build", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    fmu = out / "SkyhookControllerC.fmu"
    assert proc.stdout.strip() == str(fmu)
    return fmu


@pytest.fixture(scope="module")
def python_fmu(tmp_path_factory) -> Path:
    """The Python example, built as the README builds it."""
    out = tmp_path_factory.mktemp("skyhook_py")
    script = ROOT / "examples" / "skyhook" / "skyhook_controller.py"
    subprocess.run(
        [str(BIN / "pythonfmu"), "build", "-f", str(script), "-d", str(out)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return out / "SkyhookController.fmu"


def test_builds_and_validates_without_a_problem(c_fmu, python_fmu):
    with zipfile.ZipFile(c_fmu) as zf:
        binary = f"binaries/{fmpy.platform}/SkyhookControllerC{fmpy.sharedLibraryExtension}"
        assert sorted(zf.namelist()) == [binary, "modelDescription.xml"]
    assert validate_fmu(str(c_fmu)) == []
    signal = np.array(
        [(0.0, 0.2, 0.1), (1.0, 0.2, 0.1)], dtype=[("time", float), ("vzc", float), ("roll_rate", float)]
    )
    result = fmpy.simulate_fmu(
        str(c_fmu), stop_time=0.01, step_size=1e-3, input=signal, start_values={"c_sky": 2000.0}
    )
    # held: 0 at t=0, then -c_sky (vzc + y roll_rate) with y = +-0.665 m (track 1.33 m)
    assert result["f_act_fl"][0] == 0.0 and result["f_act_fl"][-1] == pytest.approx(-2000 * (0.2 + 0.0665))
    assert result["f_act_rr"][-1] == pytest.approx(-2000 * (0.2 - 0.0665))
    strict = subprocess.run(
        [str(BIN / "iwm-cosim"), "validate", "--strict", str(c_fmu)], capture_output=True, text=True
    )
    assert strict.returncode == 0, strict.stderr
    # the Python example's variables, one for one, plus units (the names the project's FMUs use)
    c, py = read_model_description(str(c_fmu)), read_model_description(str(python_fmu))
    assert c.coSimulation.canGetAndSetFMUstate and c.coSimulation.canSerializeFMUstate
    assert len(c.modelVariables) == len(py.modelVariables) == 42
    for cv, pv in zip(c.modelVariables, py.modelVariables, strict=True):
        for attr in ("name", "valueReference", "type", "causality", "variability", "initial", "description"):
            assert getattr(cv, attr) == getattr(pv, attr), (cv.name, attr)
        assert (cv.start is None) == (pv.start is None) and float(cv.start or 0) == float(pv.start or 0)
    pid = {v.name: v.unit for v in read_model_description(str(built_fmu("PidController"))).modelVariables}
    units = {v.name: v.unit for v in c.modelVariables}
    for name, unit in units.items():
        assert unit == pid.get(name, unit) and unit, name  # the slot's units; every variable has one
    assert {k: units[k] for k in PARAMS} == {
        "c_sky": "N.s/m",
        "u_max": "N",
        "a": "m",
        "b": "m",
        "track_front": "m",
        "track_rear": "m",
    }
    outputs = [u.variable.name for u in c.outputs]
    assert outputs == OUTPUTS and all(u.dependencies == [] for u in c.outputs)  # held: no feedthrough
    assert [u.variable.name for u in c.initialUnknowns] == OUTPUTS


def _inputs(rng: np.random.Generator, names: list[str], k: int) -> np.ndarray:
    """Inputs of step ``k``: all random, the three the law reads large enough to saturate often;
    every 97th step all zero (forces exactly 0), every 13th far beyond the limit."""
    values = rng.normal(0.0, 0.05, len(names))
    scale = {"vzc": 0.3, "pitch_rate": 0.25, "roll_rate": 0.3}
    for i, name in enumerate(names):
        if name in scale:
            values[i] = rng.normal(0.0, scale[name]) * (40.0 if k % 13 == 0 else 1.0)
    return np.zeros(len(names)) if k % 97 == 0 else values


def test_forces_equal_the_python_examples(c_fmu, python_fmu):
    runners = [FmuRunner(c_fmu, "c"), FmuRunner(python_fmu, "py")]
    try:
        for r in runners:
            r.init(0.0, **PARAMS)
        names = [v.name for v in runners[0].md.modelVariables if v.causality == "input"]
        vr_in = [runners[0].vr[n] for n in names]
        vr_out = [runners[0].vr[n] for n in OUTPUTS]
        rng = np.random.default_rng(20261219)
        steps = rng.choice([5e-4, 1e-3, 2e-3], size=3000)
        forces = {r.slave.name: [r.fmu.getReal(vr_out)] for r in runners}  # before any step: 0
        t = 0.0
        for k, h in enumerate(steps):
            u = list(_inputs(rng, names, k))
            for r in runners:
                r.fmu.setReal(vr_in, u)
                r.fmu.doStep(t, float(h))
                forces[r.slave.name].append(r.fmu.getReal(vr_out))
            t += float(h)
        every = list(range(42))
        assert runners[0].fmu.getReal(every) == runners[1].fmu.getReal(every)  # parameters, inputs too
    finally:
        for r in runners:
            r.free()
    c, py = np.array(forces["c"]), np.array(forces["py"])
    assert c.shape == (len(steps) + 1, 4) and not c[0].any()
    exact_zero = py == 0.0
    assert np.array_equal(c[exact_zero], py[exact_zero])  # an absolute floor only for exact zeros
    assert np.array_equal(np.signbit(c), np.signbit(py))  # -0.0 where Python has -0.0
    rel = np.abs(c - py)[~exact_zero] / np.abs(py[~exact_zero])
    print(f"max relative difference C vs Python: {rel.max():.3g} over {c.size} forces")
    assert rel.max() <= 1e-12
    # the inputs exercised the law: both limits, the linear range, and exact zeros
    u_max = PARAMS["u_max"]
    assert (py == u_max).mean() > 0.05 and (py == -u_max).mean() > 0.05
    assert (np.abs(py) < u_max).mean() > 0.3 and exact_zero[1:].sum() >= 4 * 30


def test_runs_in_the_controller_slot_of_compare(tmp_path, c_fmu, python_fmu):
    """Beside the Python example, in one `iwm-cosim compare`: the same metrics (to 1e-12; found equal)."""
    mine = tmp_path / "mine"
    with zipfile.ZipFile(SSP_DIR / "IwmEv.ssp") as zf:
        zf.extractall(mine)
    resources = mine / "resources"
    shutil.copy(c_fmu, resources)
    shutil.copy(python_fmu, resources)
    shutil.copy(ROOT / "examples/skyhook/SkyhookController.ssv", resources / "parameters")
    pid = (mine / "Pid.ssd").read_text()
    for variant, fmu in (("SkyhookC", "SkyhookControllerC.fmu"), ("Skyhook", "SkyhookController.fmu")):
        ssd = pid.replace('name="Pid"', f'name="{variant}"').replace("PidController.fmu", fmu)
        (mine / f"{variant}.ssd").write_text(ssd.replace("PidController.ssv", "SkyhookController.ssv"))
    proc = subprocess.run(
        [str(BIN / "iwm-cosim"), "compare", ".", "--scenario", "const_20"]
        + ["--variants", "Passive,Pid,Skyhook,SkyhookC", "--stop-time", "2.5", "--json"],
        cwd=mine,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = {r["variant"]: r for r in json.loads(proc.stdout)["runs"]}
    assert list(runs) == ["Passive", "Pid", "Skyhook", "SkyhookC"]
    assert all(r["status"] == "ok" for r in runs.values())
    c, py, passive = (runs[v]["metrics"] for v in ("SkyhookC", "Skyhook", "Passive"))
    for key, value in py.items():
        if key != "corners":
            assert c[key] == pytest.approx(value, rel=1e-12, abs=0.0), key
    assert c["bva_rms"] < 0.95 * passive["bva_rms"] and c["pitch_rms"] < 0.95 * passive["pitch_rms"]


def test_a_wrong_value_reference_is_an_error_naming_it(c_fmu):
    r = FmuRunner(c_fmu, "sky")
    try:
        r.init(0.0, c_sky=1800.0)
        with pytest.raises(FMICallException) as exc:
            r.fmu.getReal([r.vr["f_act_fl"], 4242])
        assert exc.value.status == 3  # fmi2Error
        assert "[ERROR] fmi2GetReal: no Real variable with value reference 4242" in r.log()
        with pytest.raises(FMICallException):
            r.fmu.setReal([r.vr["c_sky"]], [1.0])  # a fixed parameter, after initialization
        assert "value reference 0 is a fixed parameter" in r.log().splitlines()[-1]
        assert r.get("c_sky") == 1800.0  # refused means unchanged
    finally:
        r.free()


def _compile_host(dest: Path, flags: tuple[str, ...] = ()) -> Path:
    cmd = [*build.compiler(), "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", *flags]
    cmd += ["-I", str(build.fmi_headers()), "-o", str(dest), str(HOST_SOURCE), "-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return dest


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "ASAN_OPTIONS", "UBSAN_OPTIONS")}
    env["ASAN_OPTIONS"] = "detect_leaks=1:halt_on_error=1:abort_on_error=0"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
    return env


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the host dlopens a Linux .so")
def test_compiles_warning_free_and_runs_clean_under_sanitizers(tmp_path, c_fmu):
    # warning-free: -Wall -Wextra -Werror are build.py's own flags; -Wpedantic as well
    assert {"-Wall", "-Wextra", "-Werror"} <= set(build.CFLAGS)
    build.compile_library(tmp_path / "pedantic.so", ("-Wpedantic",))
    with zipfile.ZipFile(c_fmu) as zf:  # the shipped binary exports the FMI functions, nothing else
        zf.extractall(tmp_path / "fmu")
    shipped = tmp_path / "fmu" / "binaries" / "linux64" / "SkyhookControllerC.so"
    if shutil.which("nm"):
        nm = subprocess.run(["nm", "-D", "--defined-only", str(shipped)], capture_output=True, text=True)
        exported = {line.split()[-1] for line in nm.stdout.splitlines() if line.strip()}
        assert len(exported) == 34 and all(name.startswith("fmi2") for name in exported), exported
    library = build.compile_library(tmp_path / "asan.so", SANITIZERS)
    host = _compile_host(tmp_path / "host", SANITIZERS)
    proc = subprocess.run(
        [str(host), str(library), GUID, "2000"], capture_output=True, text=True, env=_clean_env(), timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert proc.stdout.startswith("ok 2000 steps"), proc.stdout
    for report in ("AddressSanitizer", "LeakSanitizer", "runtime error"):
        assert report not in proc.stderr, proc.stderr[-4000:]


@pytest.mark.skipif(
    shutil.which("valgrind") is None,
    reason="valgrind is not installed; the AddressSanitizer test above drives the same functions",
)
def test_the_shipped_binary_runs_clean_under_valgrind(tmp_path, c_fmu):
    with zipfile.ZipFile(c_fmu) as zf:
        zf.extractall(tmp_path / "fmu")
    shipped = tmp_path / "fmu" / "binaries" / "linux64" / "SkyhookControllerC.so"
    host = _compile_host(tmp_path / "host", ("-g",))
    proc = subprocess.run(
        ["valgrind", "-q", "--error-exitcode=99", "--leak-check=full"]
        + ["--errors-for-leak-kinds=definite,indirect,possible", str(host), str(shipped), GUID, "500"],
        capture_output=True,
        text=True,
        env=_clean_env(),
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert proc.stdout.startswith("ok 500 steps"), proc.stdout


def test_the_readme_lines_run_as_written(tmp_path):
    """README, "A controller written in C": the block as a user types it, from the project folder."""
    from test_examples import run_readme_block

    last = "iwm-cosim compare . --scenario const_20 --variants Passive,Pid,SkyhookC"
    proc = run_readme_block("### A controller written in C", tmp_path, last)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "warning" not in proc.stderr.lower(), proc.stderr
    runs = {r["variant"]: r for r in json.loads((tmp_path / "mine-c" / "compare.json").read_text())["runs"]}
    assert list(runs) == ["Passive", "Pid", "SkyhookC"] and all(r["status"] == "ok" for r in runs.values())
    assert runs["SkyhookC"]["metrics"]["bva_rms"] < 0.95 * runs["Passive"]["metrics"]["bva_rms"]
