"""Hostile inputs (issue 13): each test builds its own bad input and checks the project's standard
for bad input: exit 2 with a one-line message naming the file, element or variable, no crash, no
silent garbage, nothing left behind."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from conftest import cli as _cli
from fixtures import sspkit as kit
from fixtures.sspkit import Binding, Comp, Conn

from orchestrator import run
from orchestrator.core.errors import SspError, UserError
from orchestrator.core.slave import resource_location
from orchestrator.core.ssp.read import read_system
from orchestrator.core.ssp.write import ssd_xml

ROOT = Path(__file__).resolve().parents[1]
H = 1e-3


def _ssd(src_unit="m", dst_unit="m", factor=None, offset=None, **extra) -> bytes:
    comps = [
        Comp("p", "resources/Probe.fmu", [("y", "output", "Real", src_unit)]),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", dst_unit), ("y", "output", "Real", "m")]),
    ]
    extra.setdefault("stop_time", 0.01)
    conns = [Conn("p", "y", "g", "u", factor=factor, offset=offset)]
    return ssd_xml("Hostile", comps, conns, step_size=H, units=kit.UNITS, **extra)


@pytest.fixture
def folder(tmp_path, fmus):
    return kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": _ssd()})


# -- 1. any legal extraction path ----------------------------------------------------------------
UNSAFE = "a[1] =%#?;é(x)!,+'@&$"


def test_resource_location_is_the_plain_path_for_pythonfmu_and_a_uri_for_others(tmp_path):
    folder = tmp_path / UNSAFE
    loc = resource_location(folder, pythonfmu=True)
    assert loc == "file://" + str(folder / "resources")  # pythonfmu strips file:// and decodes only %20
    assert resource_location(folder, pythonfmu=False) == (folder / "resources").as_uri()
    assert "%5B" in resource_location(folder, pythonfmu=False)
    with pytest.raises(UserError, match=r"b%20c.*contains '%20'"):
        resource_location(tmp_path / "b%20c", pythonfmu=True)


def _run_in_child(ssp: Path, tmpdir: Path, *args: str) -> subprocess.CompletedProcess:
    """The command line in a child process whose TMPDIR is ``tmpdir`` (a crash is its exit code)."""
    env = dict(os.environ, TMPDIR=str(tmpdir))
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *args, str(ssp)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def test_fmus_load_when_the_temporary_folder_has_uri_special_characters(tmp_path, folder):
    tmpdir = tmp_path / UNSAFE
    tmpdir.mkdir()
    proc = _run_in_child(folder, tmpdir, "run", "--json", "--record", "g.y")
    assert proc.returncode == 0, (proc.returncode, proc.stderr)  # was -11 (SIGSEGV), nothing on stderr
    report = json.loads(proc.stdout)
    assert report["status"] == "ok" and report["steps"] == 10
    assert list(tmpdir.iterdir()) == []  # the extraction folder is removed


def test_our_fmus_load_from_a_temporary_folder_stock_pythonfmu_cannot_be_told(tmp_path, folder):
    """'%20' in the path: a stock pythonfmu binary would read a space (resource_location refuses
    it, above); the native layer of ours decodes the URI and hands pythonfmu the folder itself."""
    tmpdir = tmp_path / "b%20c"
    tmpdir.mkdir()
    proc = _run_in_child(folder, tmpdir, "run", "--json", "--record", "g.y")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["status"] == "ok"
    assert list(tmpdir.iterdir()) == []


# -- 3. corrupt compressed data --------------------------------------------------------------------
def _corrupt(archive: Path, member: str) -> Path:
    """Overwrite the deflate data of ``member`` in place (headers intact): 0xff starts a block of
    the reserved type, so zlib fails on it."""
    with zipfile.ZipFile(archive) as zf:
        info = zf.getinfo(member)
        assert info.compress_type == zipfile.ZIP_DEFLATED and info.compress_size > 8
    data = bytearray(archive.read_bytes())
    head = info.header_offset
    name_len = int.from_bytes(data[head + 26 : head + 28], "little")
    extra_len = int.from_bytes(data[head + 28 : head + 30], "little")
    start = head + 30 + name_len + extra_len
    data[start : start + 8] = b"\xff" * 8
    archive.write_bytes(bytes(data))
    return archive


def test_corrupt_ssd_in_an_archive_is_bad_input_naming_the_member(capsys, tmp_path, folder):
    ssp = _corrupt(kit.zip_folder(folder, tmp_path / "sys.ssp"), "SystemStructure.ssd")
    for cmd in ("validate", "run"):
        code, _, err = _cli(capsys, cmd, ssp)
        assert code == 2, err
        assert f"{ssp}!SystemStructure.ssd: cannot be read" in err and "internal error" not in err


def test_corrupt_member_inside_an_fmu_is_bad_input_naming_fmu_and_member(capsys, tmp_path, fmus, folder):
    fmu = folder / "resources" / "ToyGain.fmu"
    with zipfile.ZipFile(fmus["ToyGain"]) as zin, zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for name in zin.namelist():  # pythonfmu stores the members; deflate them to corrupt one
            zout.writestr(name, zin.read(name))
        binary = "binaries/linux64/ToyGain.so"
        assert binary in zin.namelist()
    bad = _corrupt(fmu, binary)
    ssp = kit.zip_folder(folder, tmp_path / "sys.ssp")
    code, _, err = _cli(capsys, "run", ssp)
    assert code == 2 and f"{ssp}!resources/ToyGain.fmu!{binary}: cannot be read" in err, err
    # validate: the FMU alone, the SSP folder, and a good path after them are all reported
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tempfile.tempdir = str(tmp)
    try:
        code, out, err = _cli(capsys, "validate", bad, folder, fmus["Probe"])
    finally:
        tempfile.tempdir = None
    assert code == 2
    assert f"{bad}!{binary}: cannot be read" in err
    assert f"{folder / 'resources' / 'ToyGain.fmu'}!{binary}: cannot be read" in err
    assert f"ok: {fmus['Probe']}" in out
    assert list(tmp.iterdir()) == []  # no extraction folder left behind


def test_an_fmu_that_is_not_a_zip_is_named_by_its_member_not_a_temporary_copy(capsys, tmp_path, folder):
    (folder / "resources" / "ToyGain.fmu").write_bytes(b"PK\x03\x04 not really")
    ssp = kit.zip_folder(folder, tmp_path / "sys.ssp")
    code, _, err = _cli(capsys, "run", ssp)
    assert code == 2 and f"{ssp}!resources/ToyGain.fmu: not an FMU" in err, err
    assert "iwm_exec_" not in err


# -- 4. units across connections -----------------------------------------------------------------
def test_a_connection_between_different_units_is_bad_input(capsys, tmp_path, fmus):
    folder = kit.make_ssp(tmp_path / "u", fmus, {"SystemStructure": _ssd(src_unit="m", dst_unit="m")})
    # the connectors agree with their FMUs; the FMUs' units differ across the connection
    text = (folder / "SystemStructure.ssd").read_text()
    text = text.replace(
        'startConnector="y" endElement="g" endConnector="u"',
        'startConnector="last_h" endElement="g" endConnector="u"',
    )
    text = text.replace(
        '<ssd:Connector name="y" kind="output">', '<ssd:Connector name="last_h" kind="output">', 1
    )
    text = text.replace('<ssc:Real unit="m"/>', '<ssc:Real unit="s"/>', 1)
    (folder / "SystemStructure.ssd").write_text(text)
    for cmd in ("validate", "run"):
        code, _, err = _cli(capsys, cmd, folder)
        assert code == 2, err
        assert "connection p.last_h -> g.u: connects p.last_h [s] to g.u [m]: the units differ" in err


def test_units_with_other_names_but_the_same_definition_connect():
    from orchestrator.core.structure import _same_unit

    units = dict(kit.UNITS, metre={"m": "1", "factor": "1"}, mm={"m": "1", "factor": "0.001"})
    assert _same_unit("m", "metre", units) and not _same_unit("m", "mm", units)
    assert not _same_unit("m", "s", units) and not _same_unit("m", "furlong", units)
    assert _same_unit("m", None, units) and _same_unit("", "s", units)


# -- 5. non-finite numbers in the SSD ------------------------------------------------------------------
@pytest.mark.parametrize(
    "change, message",
    [
        (
            ('startTime="0.0"', 'startTime="NaN"'),
            "DefaultExperiment: startTime='NaN' must be a finite number",
        ),
        (
            ('startTime="0.0"', 'startTime="-INF"'),
            "DefaultExperiment: startTime='-INF' must be a finite number",
        ),
        (('stopTime="0.01"', 'stopTime="NaN"'), "DefaultExperiment: stopTime='NaN' must be a finite number"),
        (('stopTime="0.01"', 'stopTime="-1"'), "DefaultExperiment: stopTime='-1' must be after startTime"),
        (('factor="2.0"', 'factor="NaN"'), "connection p.y -> g.u: ssc:LinearTransformation: factor='NaN'"),
        (('offset="0.5"', 'offset="INF"'), "connection p.y -> g.u: ssc:LinearTransformation: offset='INF'"),
        (('<ssc:BaseUnit m="1"', '<ssc:BaseUnit m="1" factor="NaN"'), "unit 'm': ssc:BaseUnit: factor='NaN'"),
    ],
)
def test_non_finite_numbers_in_the_ssd_are_refused_by_element(capsys, tmp_path, fmus, change, message):
    ssd = _ssd(factor=2.0, offset=0.5, start_time=0.0).decode()
    assert change[0] in ssd, ssd
    folder = kit.make_ssp(tmp_path / "n", fmus, {"SystemStructure": ssd.replace(*change, 1).encode()})
    with pytest.raises(
        SspError, match="SystemStructure.ssd: " + message.replace("(", r"\(").replace(".", r"\.")
    ):
        read_system(folder)
    for cmd in ("validate", "run"):
        code, _, err = _cli(capsys, cmd, folder)
        assert code == 2 and message in err, err


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_transformation_that_overflows_a_finite_output_is_named(tmp_path, fmus):
    folder = kit.make_ssp(tmp_path / "o", fmus, {"SystemStructure": _ssd(factor=1e308)})
    r = run(folder, overrides=["p.offset=10"], signals=["g.y"])
    assert r.status == "failed" and r.steps == 0
    assert "connection p.y -> g.u" in r.error and "LinearTransformation (factor 1e+308" in r.error


# -- 6. integers beyond 32 bits ------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["99999999999999", "2147483648", "-2147483649"])
def test_integer_parameters_beyond_32_bits_are_bad_input(capsys, folder, value):
    code, _, err = _cli(capsys, "run", folder, "--set", f"p.count={value}")
    assert code == 2 and f"--set p.count={value}: p.count: {value!r}" in err
    assert "outside the range of a 32-bit FMI Integer (-2147483648..2147483647)" in err


def test_integer_values_beyond_32_bits_in_an_ssv_are_refused_by_the_schema(tmp_path, fmus):
    from orchestrator.core.ssp.write import ssv_xml

    files = {"resources/p.ssv": ssv_xml("p", [("count", "Integer", 2**40, None)])}
    comps = [
        Comp("p", "resources/Probe.fmu", [("y", "output", "Real", "m")], [Binding(source="resources/p.ssv")]),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", "m")]),
    ]
    ssd = ssd_xml("I", comps, [Conn("p", "y", "g", "u")], stop_time=0.01, step_size=H, units=kit.UNITS)
    folder = kit.make_ssp(tmp_path / "i", fmus, {"SystemStructure": ssd}, files)
    with pytest.raises(SspError, match=r"p\.ssv: not a valid SSP 1\.0 SSV: .*'1099511627776' .*xs:int"):
        read_system(folder)


def test_the_largest_32_bit_integer_is_passed_unchanged(folder):
    from orchestrator.study.scenario_run import prepared

    with prepared(folder, overrides=["p.count=2147483647"], stop_time=0.001) as prep:
        prep.execution.initialize(0.001)
        assert prep.execution.get("p", "count") == 2147483647


# -- 2. sweeps keep every finished point ------------------------------------------------------------
def _spec(tmp_path: Path, ssp: Path, grid: str, **extra) -> Path:
    spec = tmp_path / "spec.toml"
    head = "".join(f"{k} = {v}\n" for k, v in extra.items())
    spec.write_text(f'ssp = "{ssp}"\nstop_time = 0.01\n{head}[grid]\n{grid}\n')
    return spec


@pytest.mark.slow
def test_a_point_that_crashes_its_worker_or_fails_is_a_row_and_the_sweep_finishes(
    capsys, monkeypatch, tmp_path, folder
):
    import pandas as pd

    monkeypatch.setenv("TMPDIR", str(tmp_path))  # a killed worker cannot remove its extraction folder

    grid = '"g.tau" = [0.1, -1.0]\n"p.crash_at" = [-1.0, 0.005]'
    spec = _spec(tmp_path, folder, grid)
    code, out, err = _cli(capsys, "sweep", spec, "--workers", "1", "--out", tmp_path / "out", "--json")
    assert code == 1, err
    rows = json.loads(out)["points"]
    assert [(r["g.tau"], r["p.crash_at"]) for r in rows] == [
        (0.1, -1.0),
        (0.1, 0.005),
        (-1.0, -1.0),
        (-1.0, 0.005),
    ]
    assert [r["status"] for r in rows] == ["ok", "failed", "error", "error"]
    assert "its worker crashed, twice (KilledWorker" in rows[1]["error"]
    assert "tau must be positive" in rows[2]["error"]
    table = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert list(table["status"]) == ["ok", "failed", "error", "error"] and table["error"].isna().tolist() == [
        True,
        False,
        False,
        False,
    ]
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["status"] == "failed"


def test_a_point_raising_any_exception_is_a_failed_row(monkeypatch, folder, tmp_path):
    import orchestrator.core.sweep
    from orchestrator.core.sweep import points, read_spec, row, run_point
    from orchestrator.study.scenario_run import ScenarioRun

    def boom(*args, **kwargs):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(orchestrator.core.sweep, "simulate", boom)
    spec = read_spec(_spec(tmp_path, folder, '"g.gain" = [1.0]'), ScenarioRun)
    (point,) = points(spec)
    result = run_point(spec, point)
    assert result == {"status": "failed", "error": "RuntimeError: boom; second line", "metrics": {}}
    assert row(point, result)["error"] == "RuntimeError: boom; second line"


@pytest.mark.parametrize(
    "change, message",
    [
        ({"ssp": '"nowhere.ssp"'}, "nowhere.ssp: no such SSP file or folder"),
        ({"scenario": '"medium"'}, "scenario 'medium'"),
        ({"variant": '"Other"'}, "no variant 'Other'"),
        ({"grid": '"g.gian" = [1.0]'}, "unknown parameter g.gian"),
        ({"grid": '"p.count" = [1, 2.5]'}, "p.count: '2.5' is not a valid Integer value"),
        ({"set": '["p.count=99999999999999"]'}, "outside the range of a 32-bit FMI Integer"),
    ],
)
def test_errors_every_point_shares_fail_before_any_worker_starts(
    capsys, monkeypatch, tmp_path, folder, change, message
):
    import distributed

    def no_cluster(*args, **kwargs):
        raise AssertionError("a Dask cluster was started")

    monkeypatch.setattr(distributed, "LocalCluster", no_cluster)
    change = dict(change)
    grid = change.pop("grid", '"g.gain" = [1.0]')
    if "ssp" in change:
        folder = change.pop("ssp").strip('"')
    spec = _spec(tmp_path, folder, grid, **change)
    code, _, err = _cli(capsys, "sweep", spec, "--out", tmp_path / "out")
    assert code == 2 and message in err, err
    assert not (tmp_path / "out" / "sweep.csv").exists()


def test_sweep_leaves_no_dask_files_and_prints_no_dask_info_lines(capsys, monkeypatch, tmp_path, folder):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.chdir(tmp_path)
    spec = _spec(tmp_path, folder, '"g.gain" = [1.0, 2.0]')
    code, _, err = _cli(capsys, "sweep", spec, "--workers", "1")
    assert code == 0, err
    assert not [ln for ln in err.splitlines() if ln.startswith("iwm-cosim: ")], err  # the tool's prefix
    assert "Scheduler at" not in err and "Start Nanny" not in err
    assert not (tmp_path / "dask-scratch-space").exists() and list(tmp.iterdir()) == []


@pytest.mark.slow
def test_sigterm_during_a_sweep_exits_130_and_keeps_the_finished_points(tmp_path, folder):
    import signal
    import time

    import pandas as pd

    spec = _spec(tmp_path, folder, '"g.gain" = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]', stop_time=2.0)
    spec.write_text(spec.read_text().replace("stop_time = 0.01\n", ""))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", "sweep", str(spec), "--workers", "1", "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            csv = out / "sweep.csv"
            if csv.exists() and "ok" in set(pd.read_csv(csv)["status"]):
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    table = pd.read_csv(out / "sweep.csv")
    assert list(table["g.gain"]) == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    statuses = list(table["status"])
    assert statuses[0] == "ok" and "interrupted" in statuses and set(statuses) <= {"ok", "interrupted"}
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    assert "interrupted; the finished points are in" in err


# -- 7. --out is checked before anything runs ------------------------------------------------------
@pytest.mark.parametrize("where", ["file", "under_file"])
@pytest.mark.parametrize("command", ["run", "convergence", "uef", "sweep", "paper"])
def test_an_unusable_out_folder_is_bad_input_before_the_run(
    capsys, monkeypatch, tmp_path, folder, where, command
):
    import orchestrator.study.scenario_run

    def no_run(*args, **kwargs):
        raise AssertionError("ran before checking --out")

    monkeypatch.setattr(orchestrator.study.scenario_run, "run", no_run)
    (tmp_path / "f").write_text("a file")
    out = tmp_path / "f" if where == "file" else tmp_path / "f" / "sub"
    argv = {
        "run": ["run", folder],
        "convergence": ["convergence", folder],
        "uef": ["uef"],
        "sweep": ["sweep", _spec(tmp_path, folder, '"g.gain" = [1.0]')],
        "paper": ["paper", folder],
    }[command]
    code, out_text, err = _cli(capsys, *argv, "--out", out)
    assert code == 2, err
    assert f"--out {out}: cannot write results there" in err and "internal error" not in err


# -- interrupts: what was recorded is kept, and metrics.json never says "ok" for a partial write ------
def _interrupted_run(folder: Path, at_step: int):
    """The RunInterrupted of a run of ``folder`` that a KeyboardInterrupt stops at step ``at_step``."""
    from orchestrator.core.errors import RunInterrupted

    def progress(k, n, t):
        if k == at_step:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted) as info:
        run(folder, signals=["g.y"], progress=progress, stop_time=0.01)
    return info.value


def test_an_interrupted_run_raises_with_the_partial_result(folder):
    interrupted = _interrupted_run(folder, 5)
    r = interrupted.result
    assert isinstance(interrupted, KeyboardInterrupt)
    assert r.status == "interrupted" and r.steps == 5 and len(r.recording) == 6
    assert "interrupted at t=0.005 s" in r.error


def test_interrupted_while_writing_the_results_metrics_json_says_so(capsys, monkeypatch, tmp_path, folder):
    import orchestrator.study.plots

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(orchestrator.study.plots, "plot_traces", interrupt)
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text('{"status": "ok"}')  # a previous run's
    code, _, err = _cli(capsys, "run", folder, "--out", out)
    assert code == 130, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and "while writing" in metrics["error"]


# -- 8. stop times that cannot end well are refused up front ---------------------------------------
def test_a_stop_time_of_more_than_a_billion_steps_is_bad_input(capsys, folder):
    code, _, err = _cli(capsys, "run", folder, "--stop-time", "1e300")
    assert code == 2 and "stop time 1e+300 s" in err and "more than 1e+09" in err, err


# -- the project's SSP: its vehicle's integer and step parameters, its road -------------------------
@pytest.fixture(scope="module")
def project_ssp():
    from conftest import SSP_DIR

    path = SSP_DIR / "IwmEv.ssp"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make ssp` (make test does)")
    return path


def test_the_project_vehicle_refuses_a_64_bit_seed_and_a_step_that_never_ends(capsys, project_ssp):
    base = ["run", project_ssp, "--variant", "Passive", "--scenario", "const_20", "--stop-time", "0.002"]
    code, _, err = _cli(capsys, *base, "--set", "vehicle.road_seed=99999999999999")
    assert code == 2 and "vehicle.road_seed: '99999999999999' is outside the range" in err, err
    code, _, err = _cli(capsys, *base, "--set", "vehicle.h_max=1e-9")  # was: never left t = 0
    assert code == 2 and "h_max must be >= 1e-06 s" in err and "--set vehicle.h_max=1e-9" in err, err


def test_a_stop_time_beyond_the_end_of_the_road_is_bad_input_before_the_run(capsys, project_ssp):
    code, _, err = _cli(
        capsys, "run", project_ssp, "--variant", "Passive", "--scenario", "const_20", "--stop-time", "20"
    )
    assert code == 2, err
    assert "stop time 20.0 s: at the scenario's reference speed the vehicle covers 400 m" in err
    assert "vehicle.road_length = 300 m" in err


# -- run(isolated=True): the same result from a child process -------------------------------------------
def test_an_isolated_run_returns_the_same_result_as_in_process(folder):
    seen = []
    kwargs = dict(signals=["g.y", "p.y"], overrides=["g.gain=3"], stop_time=0.01)
    child = run(folder, isolated=True, progress=lambda k, n, t: seen.append(k), **kwargs)
    here = run(folder, **kwargs)
    assert child.status == here.status == "ok" and child.steps == here.steps == 10
    assert child.recording.equals(here.recording) and child.recording.attrs == here.recording.attrs
    assert child.summary() | {"wall_s": 0} == here.summary() | {"wall_s": 0}
    assert seen and seen[-1] == 10


def test_an_isolated_run_reports_bad_input_failures_and_a_crashed_child(monkeypatch, tmp_path, folder):
    from orchestrator.core.errors import SimulationError

    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the killed child cannot remove its extraction folder

    with pytest.raises(UserError, match=r"unknown parameter g\.gian"):
        run(folder, isolated=True, overrides=["g.gian=1"])
    failed = run(folder, isolated=True, overrides=["p.fail_at=0.005"], signals=["g.y"])
    assert failed.status == "failed" and "injected failure" in failed.error and len(failed.recording) == 6
    assert isinstance(failed.exception, SimulationError) and failed.exception.instance == "p"
    with pytest.raises(SimulationError, match=r"child process \(pid \d+\) died of signal SIGKILL"):
        run(folder, isolated=True, overrides=["p.crash_at=0.005"])
    with pytest.raises(TypeError, match="isolatd"):
        run(folder, isolatd=True)


def test_run_interrupted_pickles_with_its_result(folder):
    import pickle

    from orchestrator.core.errors import RunInterrupted

    interrupted = _interrupted_run(folder, 3)
    back = pickle.loads(pickle.dumps(interrupted))  # as from a process pool's worker (paper)
    assert isinstance(back, RunInterrupted) and back.result.recording.equals(interrupted.result.recording)


def test_an_isolated_run_works_from_a_plain_script_without_a_main_guard(tmp_path, folder):
    script = tmp_path / "script.py"
    script.write_text(
        "from orchestrator import run\n"
        f"r = run({str(folder)!r}, isolated=True, signals=['g.y'], stop_time=0.01)\n"
        "print('status', r.status, r.steps)\n"
    )
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "status ok 10"
