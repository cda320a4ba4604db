"""The ``iwm-cosim`` command line: exit codes, one JSON object on stdout, outputs, errors."""

from __future__ import annotations

import json

import pytest
from conftest import cli as _cli
from conftest import one_json as _one_json
from fixtures import sspkit as kit
from fixtures.sspkit import Binding, Comp, Conn

from orchestrator.core.observer import read_recording
from orchestrator.core.ssp.write import ssd_xml, ssv_xml

H = 1e-3


def _system(fail_at: float = -1.0) -> bytes:
    comps = [
        Comp(
            "vehicle",
            "resources/Probe.fmu",
            [("y", "output", "Real", "m")],
            [Binding(parameters=[("fail_at", "Real", fail_at, "s")])],
        ),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", "m"), ("y", "output", "Real", "m")]),
    ]
    return ssd_xml(
        "Cli", comps, [Conn("vehicle", "y", "g", "u")], stop_time=0.02, step_size=H, units=kit.UNITS
    )


@pytest.fixture
def ssp(tmp_path, fmus):
    files = {
        "resources/scenarios/slow.ssv": ssv_xml("slow", [("gain", "Real", 0.5, "1")]),
        "resources/scenarios/fast.ssv": ssv_xml("fast", [("gain", "Real", 4.0, "1")]),
    }
    folder = kit.make_ssp(
        tmp_path / "sys", fmus, {"SystemStructure": _system(), "Failing": _system(0.0105)}, files
    )
    return kit.zip_folder(folder, tmp_path / "sys.ssp")


@pytest.mark.parametrize(
    "argv",
    [[], ["run"], ["compare"], ["validate"], ["scenarios"], ["convergence"], ["paper"], ["sweep"], ["uef"]],
)
def test_help_everywhere(capsys, argv):
    code, out, _ = _cli(capsys, *argv, "--help")
    assert code == 0 and "usage: iwm-cosim" in out


def test_run_json_is_one_object_with_the_contract_keys(capsys, ssp):
    code, out, err = _cli(capsys, "run", ssp, "--scenario", "fast", "--json", "--record", "vehicle.y,g.y")
    assert code == 0, err
    result = _one_json(out)
    assert {"metrics", "status", "wall_s", "steps"} <= set(result)
    assert result["status"] == "ok" and result["steps"] == 20 and result["scenario"] == "fast"
    assert result["wall_s"] > 0 and result["window"] == [0.0, 0.02]


def test_run_out_writes_recording_metrics_and_plot(capsys, ssp, tmp_path):
    out_dir = tmp_path / "out"
    code, out, _ = _cli(capsys, "run", ssp, "--scenario", "slow", "--set", "g.gain=-2", "--out", out_dir)
    assert code == 0 and "ok, 20 steps" in out
    df = read_recording(out_dir / "recording.parquet")
    assert df.attrs["units"]["g.y"] == "m"
    assert df["g.y"].iloc[-1] == pytest.approx(-2 * 0.5 * 0.02)  # scenario gain, then --set
    assert read_recording(out_dir / "recording.csv").shape == df.shape
    assert json.loads((out_dir / "metrics.json").read_text())["status"] == "ok"
    assert (out_dir / "traces.png").read_bytes()[:4] == b"\x89PNG"


def test_failed_simulation_exit_1_names_instance_and_reason_keeps_partial_results(capsys, ssp, tmp_path):
    out_dir = tmp_path / "failed"
    code, out, err = _cli(capsys, "run", ssp, "--variant", "Failing", "--json", "--out", out_dir)
    assert code == 1
    result = _one_json(out)
    assert result["status"] == "failed" and result["steps"] == 10
    assert "vehicle (Probe): fmi2DoStep returned discard at t=0.01 s" in result["error"]
    assert "injected failure" in err and "vehicle (Probe)" in err
    assert len(read_recording(out_dir / "recording.parquet")) == 11
    assert json.loads((out_dir / "metrics.json").read_text())["status"] == "failed"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "g.gian=1"], "unknown parameter g.gian: ToyGain has no variable 'gian'"),
        (["--set", "nope.gain=1"], "no component 'nope'"),
        (["--scenario", "medium"], "no scenario 'medium'; scenarios: fast, slow"),
        (["--variant", "Pid"], "no variant 'Pid' (Pid.ssd); variants: SystemStructure, Failing"),
        (["--stop-time", "-1"], "argument --stop-time: '-1' must be a positive number"),
        (["--algorithm", "newton"], "argument --algorithm: invalid choice: 'newton'"),
        (["--no-emc"], "--no-emc: the system has no vehicle with f_uef_<c>/k_uef_<c> inputs"),
    ],
)
def test_user_errors_exit_2_with_one_named_line(capsys, ssp, argv, message):
    code, out, err = _cli(capsys, "run", ssp, *argv, "--json")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert _one_json(out)["status"] == "error"


def test_missing_default_ssp_is_a_user_error(capsys, tmp_path, monkeypatch):
    from orchestrator.study import scenario_run as runs

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(runs.SSP_ENV, raising=False)
    monkeypatch.setattr(runs, "PROJECT_SSP", tmp_path / "nowhere" / "IwmEv.ssp")
    code, _, err = _cli(capsys, "run")
    assert code == 2 and "no SSP given" in err and "IWM_COSIM_SSP" in err and "make ssp" in err


def test_the_default_ssp_is_found_from_any_folder_or_named_by_the_environment(
    capsys, ssp, tmp_path, monkeypatch
):
    from orchestrator.study import scenario_run as runs

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(runs.SSP_ENV, raising=False)
    code, out, _ = _cli(capsys, "scenarios", "--json")  # the project's, built by make ssp
    assert code == 0 and "const_20" in {r["name"] for r in _one_json(out)["scenarios"]}
    monkeypatch.setenv(runs.SSP_ENV, str(ssp))  # the fixture SSP: scenarios slow and fast
    code, out, _ = _cli(capsys, "scenarios", "--json")
    assert code == 0 and {r["name"] for r in _one_json(out)["scenarios"]} == {"slow", "fast"}


def test_validate_ok_bad_and_fmu(capsys, ssp, tmp_path, fmus):
    code, out, _ = _cli(capsys, "validate", ssp, fmus["Probe"])
    assert code == 0 and out.count("ok:") == 2 and "variants: SystemStructure, Failing" in out
    bad = tmp_path / "bad"
    kit.make_ssp(bad, fmus, {"SystemStructure": _system().replace(b'endConnector="u"', b'endConnector="v"')})
    code, out, err = _cli(capsys, "validate", bad, "--json")
    assert code == 2
    report = _one_json(out)
    assert report["status"] == "invalid"
    assert (
        "connection vehicle.y -> g.v: component 'g' has no connector 'v'" in report["results"][0]["errors"][0]
    )
    assert "SystemStructure.ssd" in err


def test_scenarios_lists_the_parameter_sets(capsys, ssp):
    code, out, _ = _cli(capsys, "scenarios", ssp)
    assert code == 0 and out.split() == ["fast", "slow"]
    code, out, _ = _cli(capsys, "scenarios", ssp, "--json")
    assert [s["name"] for s in _one_json(out)["scenarios"]] == ["fast", "slow"]


def test_compare_runs_every_variant_and_reports_failures(capsys, ssp):
    code, out, err = _cli(capsys, "compare", ssp, "--scenario", "fast", "--json")
    assert code == 1
    report = _one_json(out)
    assert [(r["variant"], r["status"]) for r in report["runs"]] == [
        ("SystemStructure", "ok"),
        ("Failing", "failed"),
    ]
    # neither has a controller: both are "passive", told apart by their variants
    assert report["baseline"] == {
        "variant": "SystemStructure",
        "label": "passive (SystemStructure)",
        "emc": True,
    }
    assert "Failing EMC on failed" in err


@pytest.mark.parametrize(
    "spec, message",
    [
        ("grid = 3", "needs a non-empty [grid]"),
        ("", "needs either a non-empty [grid]"),
        ('[grid]\n"g.gain" = [1.0]\n[[points]]\n"g.gain" = 1.0', "needs either"),
        ('[[points]]\n"g.gain" = 1.0\n[[points]]\n"g.tau" = 1.0', "point 2 sets ['g.tau']"),
        ('[[points]]\n"g.gain" = "x"', "points entry 'g.gain' has a non-numeric value"),
        ('scenario = ["fast", "fast"]\n[grid]\n"g.gain" = [1.0]', "with a repeat"),
        ('[grid]\n"gain" = [1.0]', "is not 'component.parameter'"),
        ('[grid]\n"g.gain" = ["x"]', "non-numeric value"),
        ('colour = "red"\n[grid]\n"g.gain" = [1.0]', "unknown key(s) ['colour']"),
        ("[grid", "not valid TOML"),
    ],
)
def test_sweep_spec_errors_name_the_file_and_entry(capsys, tmp_path, spec, message):
    path = tmp_path / "bad.toml"
    path.write_text(spec)
    code, _, err = _cli(capsys, "sweep", path)
    assert code == 2 and str(path) in err and message in err


def test_sweep_runs_the_grid_on_dask_in_grid_order(capsys, tmp_path, ssp):
    spec = tmp_path / "spec.toml"
    spec.write_text(f'ssp = "{ssp}"\nstop_time = 0.01\nemc = true\n[grid]\n"g.gain" = [0.5, 4.0, 2.0]\n')
    code, out, err = _cli(capsys, "sweep", spec, "--workers", "1", "--out", tmp_path / "out", "--json")
    assert code == 0, err
    report = _one_json(out)
    assert [p["g.gain"] for p in report["points"]] == [0.5, 4.0, 2.0]
    assert all(p["status"] == "ok" for p in report["points"])
    assert (
        (tmp_path / "out" / "sweep.csv").read_text().splitlines()[0].startswith("g.gain,emc,scenario,status")
    )


def test_sweep_runs_listed_points_in_each_scenario(capsys, tmp_path, ssp):
    # The scenarios set g.gain themselves (slow 0.5, fast 4.0); the points set g.tau.
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'ssp = "{ssp}"\nstop_time = 0.01\nscenario = ["slow", "fast"]\n'
        '[[points]]\n"g.tau" = 0.2\n[[points]]\n"g.tau" = 0.05\n'
    )
    code, out, err = _cli(capsys, "sweep", spec, "--workers", "1", "--json")
    assert code == 0, err
    rows = _one_json(out)["points"]
    assert [(p["scenario"], p["g.tau"]) for p in rows] == [
        ("slow", 0.2),
        ("slow", 0.05),
        ("fast", 0.2),
        ("fast", 0.05),
    ]
    assert all(p["status"] == "ok" for p in rows)


def test_paper_and_convergence_reject_bad_arguments(capsys, ssp):
    code, _, err = _cli(capsys, "paper", ssp, "--workers", "0")
    assert code == 2 and "--workers 0" in err
    code, _, err = _cli(capsys, "convergence", ssp, "--steps", "1e-3,-2")
    assert code == 2 and "--steps" in err


def test_no_command_is_a_user_error(capsys):
    code, _, err = _cli(capsys)
    assert code == 2 and "required" in err


def test_long_runs_print_progress_lines_on_stderr(capsys, ssp):
    code, out, err = _cli(capsys, "run", ssp, "--stop-time", "1.0", "--record", "g.y", "--json")
    assert code == 0 and _one_json(out)["steps"] == 1000
    lines = [ln for ln in err.splitlines() if "steps" in ln]
    assert len(lines) == 10 and "100 %" in lines[-1] and "1000/1000 steps" in lines[-1]


def test_uef_json_and_csv_agree_and_are_physical(capsys, tmp_path):
    import pandas as pd

    code, out, err = _cli(capsys, "uef", "--out", tmp_path, "--json")
    assert code == 0, err
    rows = _one_json(out)["rows"]
    csv = pd.read_csv(tmp_path / "uef_characteristic.csv", index_col=["i_q", "ecc"])
    units = json.loads((tmp_path / "uef_characteristic.units.json").read_text())
    assert units["force_mean"] == "N" and units["ecc"] == "m" and len(csv) == len(rows)
    assert (tmp_path / "uef_characteristic.png").stat().st_size > 0
    for row in rows:
        assert row["force_min"] <= row["force_mean"] <= row["force_max"]
        assert csv.loc[(row["i_q"], row["ecc"]), "force_mean"] == row["force_mean"]
    for current in {r["i_q"] for r in rows}:
        force = [r["force_mean"] for r in sorted(rows, key=lambda r: r["ecc"]) if r["i_q"] == current]
        assert abs(force[0]) < 1e-6 * max(force)  # symmetric at zero eccentricity
        assert all(b > a for a, b in zip(force, force[1:], strict=False))


def _rezip(src, dst, drop=(), replace=None):
    """Copy FMU ``src`` to ``dst`` without the members in ``drop`` and with ``replace`` applied."""
    import zipfile

    replace = replace or {}
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename in drop:
                continue
            zout.writestr(item, replace.get(item.filename, zin.read(item.filename)))
    return dst


def test_broken_fmus_are_bad_input_named_before_any_native_code_runs(capsys, fmus, tmp_path):
    fmu = fmus["ToyGain"]
    with __import__("zipfile").ZipFile(fmu) as z:
        names = z.namelist()
    binary = "binaries/linux64/ToyGain.so"  # the native layer (pythonfmu's binary is beside it)
    assert binary in names
    no_binary = _rezip(fmu, tmp_path / "nobin.fmu", drop={binary})
    code, _, err = _cli(capsys, "validate", no_binary)
    assert code == 2 and f"no binary for this platform ({binary} is missing)" in err
    no_backend = _rezip(fmu, tmp_path / "nobackend.fmu", drop={"binaries/linux64/libpythonfmu-export.so"})
    code, _, err = _cli(capsys, "validate", no_backend)
    assert code == 2 and "binaries/linux64/libpythonfmu-export.so is missing (pythonfmu's binary" in err, err
    no_module = _rezip(fmu, tmp_path / "nomod.fmu", replace={"resources/slavemodule.txt": b"nowhere"})
    code, _, err = _cli(capsys, "validate", no_module)
    assert code == 2 and "resources/slavemodule.txt names 'nowhere', which is not in resources/" in err
    md = __import__("zipfile").ZipFile(fmu).read("modelDescription.xml")
    no_guid = _rezip(
        fmu, tmp_path / "noguid.fmu", replace={"modelDescription.xml": md.replace(b"guid=", b"gxid=")}
    )
    code, _, err = _cli(capsys, "validate", no_guid)
    assert code == 2 and "invalid modelDescription.xml: " in err
    assert not err.rstrip().endswith(":")  # fmpy's reasons follow on later lines: kept


def test_record_needs_instance_dot_variable(capsys, ssp):
    code, _, err = _cli(capsys, "run", ssp, "--record", ",,,")
    assert code == 2 and "no signals given" in err
    code, _, err = _cli(capsys, "run", ssp, "--record", "vehicle")
    assert code == 2 and "signal 'vehicle': expected INSTANCE.VARIABLE" in err


def test_validate_checks_every_scenario_against_the_fmu(capsys, tmp_path, fmus):
    files = {"resources/scenarios/bad.ssv": ssv_xml("bad", [("gane", "Real", 0.5, "1")])}
    folder = kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": _system()}, files)
    code, _, err = _cli(capsys, "validate", folder)
    assert code == 2 and "bad.ssv" in err and "gane" in err
