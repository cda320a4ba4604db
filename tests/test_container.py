"""The whole system as one FMU (orchestrator/core/container.py, `iwm-cosim container`, `make container`):
a valid FMU that fmpy runs, equal to the orchestrator's Jacobi master, with the bindings applied."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import SSP_DIR
from fixtures import sspkit as kit
from fixtures.sspkit import Comp, Conn
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from lxml import etree

from orchestrator import run
from orchestrator.cli import main
from orchestrator.core.errors import UserError
from orchestrator.core.ssp.read import read_system
from orchestrator.core.ssp.write import ssd_xml
from orchestrator.study.system_fmu import build_container

STOP = 1.0  # s simulated of const_20 (the default scenario)
PERTURBED = "controller.q_re=2000"  # the README's --set example: the DMPC's eccentricity weight
CORNERS = ("fl", "fr", "rl", "rr")

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def _readme_snippet() -> str:
    """The README's fmpy lines for the container, as written."""
    (block,) = re.findall(r"```python\n(from fmpy import simulate_fmu\n.*?IwmEvSystem.*?)```", README, re.S)
    return block


def _ssp():
    path = SSP_DIR / "IwmEv.ssp"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make ssp` (make test does)")
    return path


def _simulate(fmu, stop, out) -> tuple[np.ndarray, str]:
    """The README's fmpy snippet on ``fmu`` for ``stop`` s, in a child process as another tool
    would run it. Returns the result and what the FMU logged (fmpy prints it on stdout)."""
    code = _readme_snippet()
    assert code.count('"build/fmus/IwmEvSystem.fmu"') == 1 and code.count("stop_time=1.0") == 1
    code = code.replace('"build/fmus/IwmEvSystem.fmu"', repr(str(fmu))).replace(
        "stop_time=1.0", f"stop_time={stop}"
    )
    code += f"\nimport numpy\nnumpy.save({str(out)!r}, r)\n"
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.load(out), proc.stdout


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """The default container (DMPC, const_20), built once."""
    return build_container(_ssp(), out=tmp_path_factory.mktemp("container") / "IwmEvSystem.fmu")


@pytest.fixture(scope="session")
def simulated(built):
    """The default container and 1 s of it in fmpy: (info, result, log)."""
    result, log = _simulate(built.path, STOP, built.path.with_name("result.npy"))
    return built, result, log


@pytest.fixture(scope="session")
def perturbed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("perturbed")
    info = build_container(_ssp(), out=folder / "Perturbed.fmu", overrides=[PERTURBED])
    result, _ = _simulate(info.path, 0.5, folder / "result.npy")
    return info, result


def _worst(result: np.ndarray, recording, names) -> tuple[float, str]:
    """The largest difference between the container's and the orchestrator's signal, relative to
    the signal's largest magnitude, and its name."""
    t = recording.index.to_numpy()
    assert np.allclose(result["time"], t, rtol=0, atol=1e-12 * max(1.0, abs(t).max()))
    worst = (0.0, "")
    for name in names:
        a, b = result[name], recording[name].to_numpy()
        scale = max(np.max(np.abs(b)), np.finfo(float).tiny)
        worst = max(worst, (float(np.max(np.abs(a - b)) / scale), name))
    return worst


def test_fmpy_validate_finds_no_problem(built):
    info = built
    assert validate_fmu(str(info.path)) == []


@pytest.mark.slow
def test_the_runtime_logs_three_lines_and_goes_on(simulated):
    _, result, log = simulated
    lines = [ln for ln in log.splitlines() if ln.startswith("[")]
    assert len(lines) == 3 and "[ERROR] Solver configure...." in lines, log
    assert len(result) == round(STOP / 1e-3) + 1 and np.isfinite(result["vehicle.az"]).all()


def test_outputs_named_described_with_the_embedded_units(built):
    info = built
    md = read_model_description(str(info.path))
    names = [v.name for v in md.modelVariables]
    assert len(names) == len(set(names))
    assert all(v.description for v in md.modelVariables)
    outputs = {v.name: v for v in md.modelVariables if v.causality == "output"}
    assert not [v for v in md.modelVariables if v.causality in ("input", "parameter")]
    vehicle = read_model_description(str(SSP_DIR.parent / "fmus" / "VehicleRoad.fmu"))
    uef = read_model_description(str(SSP_DIR.parent / "fmus" / "PmsmUef.fmu"))
    expected = {f"vehicle.{v.name}": v.unit for v in vehicle.modelVariables if v.causality == "output"}
    for c in CORNERS:
        expected.update({f"uef_{c}.{v.name}": v.unit for v in uef.modelVariables if v.causality == "output"})
        expected[f"controller.f_act_{c}"] = "N"
    assert {n: v.unit for n, v in outputs.items()} == expected == info.outputs
    units = {v.unit for v in md.modelVariables if v.name != "time"}
    assert None not in units and {u.name for u in md.unitDefinitions} == units >= set(expected.values())
    assert md.defaultExperiment.stepSize == "0.001"  # the SSD's macro step
    assert float(md.defaultExperiment.stopTime) == 10.0  # const_20's duration


@pytest.mark.slow
def test_matches_the_jacobi_master_not_gauss_seidel(simulated):
    """The container steps every FMU from the outputs at the step's start (Jacobi): equal to
    `run --algorithm jacobi --coupling jacobian` on every exposed output; Gauss-Seidel (other
    order) and the zero-order hold (k_uef links dropped) are visibly different."""
    info, result, _ = simulated
    names = list(info.outputs)
    common = dict(scenario="const_20", stop_time=STOP, signals=names)
    jacobi = run(_ssp(), algorithm="jacobi", coupling="jacobian", **common).raise_for_status()
    worst, name = _worst(result, jacobi.recording, [n for n in names if n.startswith("vehicle.")])
    assert worst <= 1e-9, name
    worst, name = _worst(result, jacobi.recording, names)
    assert worst <= 1e-9, name
    assert np.max(np.abs(result["vehicle.vx"][-100:] - 20.0)) < 0.5  # the const_20 scenario runs
    for kwargs in (dict(algorithm="gauss-seidel"), dict(algorithm="jacobi", coupling="zoh")):
        other = run(_ssp(), **kwargs, **common).raise_for_status()
        assert _worst(result, other.recording, ["vehicle.ecc_fl", "vehicle.az"])[0] > 1e-2, kwargs


@pytest.mark.slow
def test_a_perturbed_parameter_acts_as_run_set_does(simulated, perturbed):
    info, result = perturbed
    assert info.start_values["controller.q_re"] == 2000.0
    assert simulated[0].start_values["controller.q_re"] != 2000.0
    names = ["vehicle.az", "vehicle.ecc_fl", "vehicle.roll", "controller.f_act_fl", "controller.f_act_rr"]
    ref = run(
        _ssp(), scenario="const_20", stop_time=0.5, algorithm="jacobi", overrides=[PERTURBED], signals=names
    ).raise_for_status()
    assert _worst(result, ref.recording, names)[0] <= 1e-9
    default = simulated[1][: len(result)]
    change = np.max(np.abs(result["controller.f_act_fl"] - default["controller.f_act_fl"]))
    assert change > 1e-2 * np.max(np.abs(default["controller.f_act_fl"]))


def test_link_variables_do_not_take_the_outputs_names(built):
    info = built
    with zipfile.ZipFile(info.path) as zf:
        root = etree.fromstring(zf.read("modelDescription.xml"))
    local = [sv.get("name") for sv in root.iter("ScalarVariable") if sv.get("causality") == "local"]
    system = read_system(_ssp())
    # one per connected output of the SSD (an output feeding several inputs is one variable)
    assert sorted(local) == sorted(
        {f"link.{c.start_element}.{c.start_connector}" for c in system.connections}
    )
    assert "link.uef_fl.stiffness" in local and "vehicle.ecc_fl" in info.outputs
    assert info.links == len(system.connections) == 96 and len(info.outputs) == 97  # the README's counts


def test_cli_builds_another_variant_and_scenario(tmp_path, capsys):
    out = tmp_path / "Passive.fmu"
    code = main(
        [
            "container",
            str(_ssp()),
            "--variant",
            "Passive",
            "--scenario",
            "accel_0_5",
            "--out",
            str(out),
            "--json",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    # no controller: the vehicle's and the UEFs' outputs, 15 connections per corner
    assert summary["variant"] == "Passive" and summary["outputs"] == 57 + 4 * 9 and summary["links"] == 60
    assert summary["stop_time"] == 6.0  # accel_0_5's duration
    assert validate_fmu(str(out)) == []
    md = read_model_description(str(out))
    assert float(md.defaultExperiment.stopTime) == 6.0
    assert not [v for v in md.modelVariables if v.name.startswith("controller.")]
    # the toolbox's own note on its initialization order (README), not its "not connected" lines
    assert "Loop of links through the embedded FMU 'vehicle.fmu'" in captured.err
    assert "is not connected" not in captured.err


def test_cli_writes_the_fmu_and_refuses_bad_input(tmp_path, capsys):
    code = main(["container", str(_ssp()), "--scenario", "nope", "--out", str(tmp_path / "x.fmu")])
    err = capsys.readouterr().err
    assert code == 2 and "no scenario 'nope'" in err and len(err.strip().splitlines()) == 1
    code = main(["container", str(_ssp()), "--out", str(tmp_path / "x.zip")])
    assert code == 2 and "ending in .fmu" in capsys.readouterr().err
    code = main(["container", str(_ssp()), "--set", "vehicle.nope=1", "--out", str(tmp_path / "x.fmu")])
    assert code == 2 and "vehicle.nope" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    code = main(["container", str(_ssp()), "--out", str(tmp_path / "file" / "x.fmu")])
    assert code == 2 and "cannot write" in capsys.readouterr().err
    assert not (tmp_path / "x.fmu").exists()


def test_a_linear_transformation_is_refused(tmp_path):
    from fmus.build import build_fmu

    fmus = {n: build_fmu(kit.SPECS[n], tmp_path / "fmus") for n in ("Probe", "ToyGain")}
    comps = [
        Comp("vehicle", "resources/Probe.fmu", [("y", "output", "Real", "m")]),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", "m"), ("y", "output", "Real", "m")]),
    ]
    ssd = ssd_xml("T", comps, [Conn("vehicle", "y", "g", "u", factor=2.0)], step_size=1e-3, units=kit.UNITS)
    folder = kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": ssd})
    with pytest.raises(UserError, match=r"vehicle\.y -> g\.u.*LinearTransformation"):
        build_container(folder, out=tmp_path / "x.fmu", scenario=None, stop_time=1.0)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the C host dlopens binaries/linux64/*.so")
def test_a_c_host_without_python_runs_the_container_as_fmpy_does(simulated, tmp_path):
    """The container's runtime loads our embedded FMUs, whose native layer brings the Python: the
    C host (tests/test_c_host.py) steps it 100 ms with no Python of its own, equal to fmpy's run."""
    from test_c_host import HOST_SOURCE, bare_env, compile_c

    info, result, _ = simulated
    exe = compile_c(tmp_path / "c_host", HOST_SOURCE)
    folder = tmp_path / "container"
    with zipfile.ZipFile(info.path) as zf:
        zf.extractall(folder)
    md = read_model_description(str(info.path))
    names = ["vehicle.az", "vehicle.zc", "vehicle.distance", "controller.f_act_fl"]
    vrs = {v.name: v.valueReference for v in md.modelVariables if v.name in names}
    binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    uri = (folder / "resources").as_uri()
    args = [
        str(exe),
        "100",
        "0.001",
        "1",
        str(binary),
        md.guid,
        uri,
        "1",
        ",".join(str(vrs[n]) for n in names),
        "-",
    ]
    proc = subprocess.run(args, capture_output=True, text=True, env=bare_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = {int(line.split()[2]): float(line.split()[3]) for line in proc.stdout.splitlines()}
    k = int(np.argmin(np.abs(result["time"] - 0.1)))
    assert result["time"][k] == pytest.approx(0.1, abs=1e-9)
    for n in names:
        assert got[vrs[n]] == pytest.approx(float(result[n][k]), rel=1e-12, abs=1e-300), n
