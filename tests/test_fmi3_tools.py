"""The FMI 3.0 FMUs in the other tools of this environment, as the README's "FMI 3.0" section
says: Ecos runs an export of IwmEv3.ssp and gives what it gives on the FMI 2.0 export, and so does
fmu-manipulation-toolbox's container of the FMI 3.0 FMUs; libcosim (libcosimpy 0.0.6) and fmpy's
``simulate_ssp`` (0.3.32) do not load FMI 3.0 FMUs. If one of those two starts to, its test fails:
the README is then to be updated."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import SSP_DIR
from test_tools import tool

from orchestrator.core.export import export
from orchestrator.study.scenario_run import ScenarioRun

STOP = 0.5  # s


@pytest.fixture(scope="module")
def exports(tmp_path_factory) -> dict[str, Path]:
    """The Pid variant, const_20, exported from each archive (one system, its bindings applied)."""
    out = tmp_path_factory.mktemp("exports")
    return {
        v: Path(
            export(ScenarioRun(SSP_DIR / name, variant="Pid", scenario="const_20"), out / f"{v}.ssp")["out"]
        )
        for v, name in (("2", "IwmEv.ssp"), ("3", "IwmEv3.ssp"))
    }


def test_ecos_runs_the_fmi3_export_as_the_fmi2_one(exports, tmp_path):
    runs = {}
    for v, path in exports.items():
        proc = tool("ecos", path, STOP, tmp_path, parameter_set="parameters")
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[v] = proc.result
    a, b = runs["2"], runs["3"]
    assert a.shape == b.shape == (round(STOP / 1e-3), 7)
    scale = np.abs(a).max(axis=0)
    assert (scale > 0).all() and np.isfinite(b).all()
    assert (np.abs(a - b).max(axis=0) / scale).max() <= 1e-12  # measured: 0


def test_libcosim_does_not_load_the_fmi3_fmus(exports, tmp_path):
    proc = tool("libcosim", exports["3"], STOP, tmp_path)
    assert proc.returncode != 0 and "Unable to create execution" in proc.stderr, proc.stderr[-2000:]
    assert tool("libcosim", exports["2"], 0.01, tmp_path).returncode == 0  # (the FMI 2.0 export loads)


def test_fmpy_simulate_ssp_does_not_load_the_fmi3_fmus(exports, tmp_path):
    proc = tool("fmpy", exports["3"], STOP, tmp_path)
    assert proc.returncode != 0 and "binaries/linux64/" in proc.stderr, proc.stderr[-2000:]


def test_a_container_of_the_fmi3_fmus_gives_the_fmi2_containers_numbers(tmp_path):
    """``iwm-cosim container build/ssp/IwmEv3.ssp``: fmu-manipulation-toolbox embeds the FMI 3.0
    FMUs in its FMI 2.0 container (it warns so); 0.2 s of each container in fmpy, a child process."""
    from test_container import _simulate

    from orchestrator.study.system_fmu import build_container

    runs = {}
    for v, name in (("2", "IwmEv.ssp"), ("3", "IwmEv3.ssp")):
        info = build_container(SSP_DIR / name, out=tmp_path / v / "IwmEvSystem.fmu")
        runs[v], _ = _simulate(info.path, 0.2, tmp_path / f"{v}.npy")
    a, b = runs["2"], runs["3"]
    assert a.dtype.names == b.dtype.names and len(a) == len(b) == 201
    moving = 0
    for n in a.dtype.names[1:]:
        scale = np.abs(a[n]).max()
        moving += np.ptp(a[n]) > 0
        assert np.isfinite(b[n]).all() and np.abs(a[n] - b[n]).max() <= 1e-12 * max(scale, 1e-300), n
    assert moving >= 0.7 * (len(a.dtype.names) - 1)
