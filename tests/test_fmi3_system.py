"""The coupled system on the FMI 3.0 FMUs: build/ssp/IwmEv3.ssp (the three variants on
build/fmus/fmi3), a system mixing FMI 2.0 and 3.0 components, ``iwm-cosim validate`` on FMI 3.0,
and bad FMI 3.0 input named in the error."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import SSP_DIR, built_fmu, cli, one_json
from fmpy import read_model_description

from orchestrator.core.errors import UserError
from orchestrator.core.simulation import simulate
from orchestrator.study.scenario_run import ScenarioRun

SSP2, SSP3 = SSP_DIR / "IwmEv.ssp", SSP_DIR / "IwmEv3.ssp"
NAMES = ["PmsmUef", "DpccDrive", "VehicleRoad", "DmpcController", "PidController"]
CORNERS = ("fl", "fr", "rl", "rr")
# besides the metric signals (the vehicle's) and the UEF: every other FMU's outputs
EXTRA = tuple(
    [f"uef_{c}.stiffness" for c in CORNERS]
    + [f"drive_{c}.{v}" for c in CORNERS for v in ("torque", "i_a")]
    + [f"controller.f_act_{c}" for c in CORNERS]
)
REL = 1e-12  # the agreement: relative to each signal's largest magnitude


def _signals(variant: str) -> tuple[str, ...]:
    from orchestrator.study.metrics import metric_signals

    return (*metric_signals(), *[f"uef_{c}.force" for c in CORNERS], *EXTRA)


def _worst(a, b) -> float:
    """The largest difference of two recordings, each column relative to its largest magnitude."""
    assert list(a.columns) == list(b.columns)
    worst = 0.0
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        assert np.isfinite(x).all() and np.isfinite(y).all(), c
        worst = max(worst, float(np.max(np.abs(x - y)) / max(np.max(np.abs(x)), 1e-300)))
    return worst


def _run(ssp: Path, variant: str, scenario: str, **kw):
    spec = ScenarioRun(
        ssp=ssp, variant=variant, scenario=scenario, stop_time=1.0, signals=_signals(variant), **kw
    )
    result = simulate(spec)
    assert result.status == "ok", result.error
    return result


def test_iwmev3_holds_the_three_variants_on_fmi3_fmus_and_validates(capsys):
    with zipfile.ZipFile(SSP3) as zf:
        names = zf.namelist()
        assert {"SystemStructure.ssd", "Pid.ssd", "Passive.ssd"} <= set(names)
        fmus = sorted(n for n in names if n.endswith(".fmu"))
        assert [Path(n).stem for n in fmus] == sorted(NAMES)
        for n in fmus:
            with zf.open(n) as f, zipfile.ZipFile(f) as inner:
                assert b'fmiVersion="3.0"' in inner.read("modelDescription.xml")[:400], n
    code, out, _ = cli(capsys, "validate", "--strict", "--json", str(SSP3))
    report = one_json(out)["results"][0]
    assert code == 0 and report["ok"], report
    assert sorted(report["variants"]) == ["Passive", "Pid", "SystemStructure"]
    assert sum(c.endswith(".fmu") for c in report["checked"]) == 5, report["checked"]


@pytest.mark.parametrize("name", NAMES)
def test_iwm_cosim_validate_checks_each_fmi3_fmu(capsys, name):
    code, out, _ = cli(capsys, "validate", "--strict", "--json", str(built_fmu(name, "3.0")))
    report = one_json(out)["results"][0]
    assert code == 0 and report["ok"] and not report["warnings"], report


@pytest.mark.parametrize("variant", ["SystemStructure", "Pid"])
@pytest.mark.parametrize("scenario", ["const_20", "accel_0_5"])
def test_the_coupled_fmi3_system_gives_the_fmi2_systems_results(variant, scenario):
    """1 s of the whole system (Gauss-Seidel, 1 ms), every FMU's outputs recorded each step."""
    a, b = _run(SSP2, variant, scenario), _run(SSP3, variant, scenario)
    assert len(a.recording) == len(b.recording) == 1001
    moving = [c for c in a.recording.columns if c != "time" and np.ptp(a.recording[c].to_numpy()) > 0]
    assert len(moving) >= 0.8 * (len(a.recording.columns) - 1), moving  # the inputs reach the outputs
    assert _worst(a.recording, b.recording) <= REL  # measured: 0 (bit-identical)


def test_an_integer_parameter_reaches_an_fmi3_fmu_as_int32():
    """``--set controller.qp_solver=0`` (OSQP instead of DAQP) is an fmi3SetInt32: the FMI 3.0 run
    moves away from the default and onto the FMI 2.0 run with the same override."""
    over = ("controller.qp_solver=0",)
    default = _run(SSP3, "SystemStructure", "const_20")
    a, b = (
        _run(SSP2, "SystemStructure", "const_20", overrides=over),
        _run(SSP3, "SystemStructure", "const_20", overrides=over),
    )
    assert _worst(default.recording, b.recording) > 1e-9
    assert _worst(a.recording, b.recording) <= REL


def _mixed_folder(tmp_path: Path, fmi3: tuple[str, ...]) -> Path:
    """The FMI 2.0 archive unpacked, with the FMUs named in ``fmi3`` replaced by their FMI 3.0 builds."""
    folder = tmp_path / "mixed ssp [ä]"
    with zipfile.ZipFile(SSP2) as zf:
        zf.extractall(folder)
    for name in fmi3:
        shutil.copyfile(built_fmu(name, "3.0"), folder / "resources" / f"{name}.fmu")
    return folder


@pytest.mark.parametrize(
    "fmi3", [("VehicleRoad",), ("DmpcController", "PmsmUef")], ids=["vehicle", "ctrl+uef"]
)
def test_a_system_mixing_fmi2_and_fmi3_components_runs_and_agrees(tmp_path, fmi3):
    folder = _mixed_folder(tmp_path, fmi3)
    for name in fmi3:
        assert read_model_description(str(folder / "resources" / f"{name}.fmu")).fmiVersion == "3.0"
    assert read_model_description(str(folder / "resources" / "DpccDrive.fmu")).fmiVersion == "2.0"
    a, b = _run(SSP2, "SystemStructure", "const_20"), _run(folder, "SystemStructure", "const_20")
    assert _worst(a.recording, b.recording) <= REL


def _edit_ssd(folder: Path, old: str, new: str) -> None:
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text()
    assert old in text
    ssd.write_text(text.replace(old, new, 1))


def test_an_ssd_connector_of_the_wrong_type_on_an_fmi3_fmu_is_named(tmp_path):
    folder = _mixed_folder(tmp_path, ("VehicleRoad",))
    _edit_ssd(
        folder,
        '<ssd:Connector name="torque_fl" kind="input">\n            <ssc:Real unit="N.m"/>',
        '<ssd:Connector name="torque_fl" kind="input">\n            <ssc:Integer/>',
    )
    with pytest.raises(UserError) as err:
        _run(folder, "SystemStructure", "const_20")
    text = str(err.value)
    assert "'vehicle'" in text and "'torque_fl'" in text and "ssc:Integer" in text and "Float64" in text, text


def test_an_ssd_connector_the_fmi3_fmu_does_not_have_is_named(tmp_path):
    folder = _mixed_folder(tmp_path, ("VehicleRoad",))
    _edit_ssd(
        folder,
        '<ssd:Connector name="torque_fl" kind="input">',
        '<ssd:Connector name="torque_xx" kind="input">',
    )
    with pytest.raises(UserError) as err:
        _run(folder, "SystemStructure", "const_20")
    assert "'torque_xx' is not a variable of" in str(err.value) and "VehicleRoad.fmu" in str(err.value)


def test_the_independent_variable_cannot_be_wired_as_an_input(tmp_path):
    folder = _mixed_folder(tmp_path, ("VehicleRoad",))
    _edit_ssd(
        folder, '<ssd:Connector name="torque_fl" kind="input">', '<ssd:Connector name="time" kind="input">'
    )
    with pytest.raises(UserError) as err:
        _run(folder, "SystemStructure", "const_20")
    assert "'time' is an input but the FMU's is independent" in str(err.value), str(err.value)


def test_an_unknown_parameter_of_an_fmi3_fmu_is_named():
    with pytest.raises(UserError) as err:
        _run(SSP3, "SystemStructure", "const_20", overrides=("vehicle.no_such_parameter=1",))
    assert "no_such_parameter" in str(err.value), str(err.value)


def _rewritten(tmp_path: Path, name: str, old: bytes, new: bytes) -> Path:
    """FMU ``name`` (FMI 3.0) with ``old`` replaced by ``new`` in its modelDescription.xml."""
    src, dst = built_fmu(name, "3.0"), tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                assert old in data
                data = data.replace(old, new, 1)
            zout.writestr(info, data)
    return dst


@pytest.mark.parametrize(
    "old, new, message",
    [
        (b'fmiVersion="3.0"', b'fmiVersion="2.0"', "invalid modelDescription.xml"),
        (b'fmiVersion="3.0"', b'fmiVersion="4.0"', "4.0"),
    ],
    ids=["claims-2.0", "claims-4.0"],
)
def test_an_fmi3_fmu_with_a_wrong_fmi_version_is_named(tmp_path, capsys, old, new, message):
    from orchestrator.core.fmufile import FmuFile

    path = _rewritten(tmp_path, "PidController", old, new)
    with pytest.raises(UserError) as err:
        FmuFile(path, label="PidController.fmu").close()
    assert "PidController.fmu" in str(err.value) and message in str(err.value), str(err.value)
    code, out, _ = cli(capsys, "validate", "--json", str(path))
    report = one_json(out)["results"][0]
    assert code != 0 and not report["ok"] and report["errors"], report


def test_an_fmi3_fmu_without_its_platform_binary_is_named(tmp_path):
    from orchestrator.core.fmufile import FmuFile

    src, dst = built_fmu("PidController", "3.0"), tmp_path / "PidController.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if not info.filename.startswith("binaries/x86_64-linux/"):
                zout.writestr(info, zin.read(info))
    with pytest.raises(UserError) as err:
        FmuFile(dst, label="PidController.fmu").close()
    assert "binaries/x86_64-linux/PidController.so is missing" in str(err.value), str(err.value)


def test_time_is_the_end_of_the_last_step_and_pythonfmu3_drops_the_start_time(tmp_path):
    """docs/design.md, "FMI 3.0": pythonfmu3's fmi3EnterInitializationMode does not pass the start
    time on, so ``time`` reads 0 until the first step, then the end of each step."""
    from fmpy import extract
    from fmpy.fmi3 import FMU3Slave

    path = built_fmu("PidController", "3.0")
    md = read_model_description(str(path))
    vr = next(v.valueReference for v in md.modelVariables if v.name == "time")
    assert vr == 0 and [v.name for v in md.modelVariables if v.causality == "independent"] == ["time"]
    fmu = FMU3Slave(
        guid=md.guid,
        unzipDirectory=extract(str(path), str(tmp_path / "x")),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="pid",
    )
    fmu.instantiate()
    try:
        fmu.enterInitializationMode(startTime=2.0)
        fmu.exitInitializationMode()
        assert fmu.getFloat64([vr]) == [0.0]
        t = 2.0
        for _ in range(3):
            fmu.doStep(t, 1e-3)
            t += 1e-3
            assert fmu.getFloat64([vr]) == [t]
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_a_variable_of_an_fmi3_type_the_master_does_not_set_is_named(tmp_path):
    """A third-party FMI 3.0 FMU may have a Float32 parameter: binding one is an error that names
    the component, the variable and its type, not an internal error."""
    folder = tmp_path / "ssp"
    with zipfile.ZipFile(SSP3) as zf:
        zf.extractall(folder)
    fmu = _rewritten(tmp_path, "PidController", b'<Float64 name="kp_heave"', b'<Float32 name="kp_heave"')
    shutil.copyfile(fmu, folder / "resources" / "PidController.fmu")
    with pytest.raises(UserError) as err:
        _run(folder, "Pid", "const_20")
    text = str(err.value)
    assert "controller.kp_heave" in text and "Float32" in text and "does not set" in text, text
