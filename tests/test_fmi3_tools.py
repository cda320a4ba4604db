"""The FMI 3.0 FMUs in the other tools of this environment, as the README's "FMI 3.0" section
says: Ecos runs an export of IwmEv3.ssp and gives what it gives on the FMI 2.0 export; libcosim
(libcosimpy 0.0.6) and fmpy's ``simulate_ssp`` (0.3.32) do not load FMI 3.0 FMUs. If one of the
last two starts to, its test fails: the README is then to be updated."""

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
