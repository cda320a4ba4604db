"""The paper study's tables and findings, from synthetic results (the runs are the orchestrator's)."""

from __future__ import annotations

import pandas as pd
import pytest

from orchestrator.study.metrics import METRIC_KEYS
from orchestrator.study.paper.jobs import Job, jobs_for
from orchestrator.study.paper.tables import PAPER_TABLE_1, controller_table, emc_table


def _result(scale: float, uef: float = 100.0) -> dict:
    metrics = {
        k: scale * v for k, v in zip(METRIC_KEYS, (0.6, 0.007, 400.0, 0.01, 0.0015, 1.7e-4), strict=True)
    }
    rec = pd.DataFrame({"uef_fl.force": [uef, -uef]}, index=[0.0, 1.0])
    return {"status": "ok", "metrics": metrics, "recording": rec, "error": None, "window": None}


def test_jobs_cover_every_variant_with_and_without_emc():
    from fmus.models.scenario import PAPER_SCENARIOS

    jobs = jobs_for(["SystemStructure", "Passive", "Pid"], PAPER_SCENARIOS)
    keys = {j.key for j in jobs}
    for v in ("SystemStructure", "Passive", "Pid"):
        assert {f"const_20_{v}_emc_on", f"const_20_{v}_emc_off", f"accel_0_5_{v}_emc_on"} <= keys
    for name in PAPER_SCENARIOS:
        assert {f"{name}_Passive_emc_off", f"{name}_Passive_emc_on", f"{name}_Pid_emc_on"} <= keys
    assert len(keys) == len(jobs)
    assert Job("Passive", "const_20", False).key == "const_20_Passive_emc_off"


def test_controller_table_reports_decreases_against_passive_in_paper_units():
    results = {
        "accel_0_5_Passive_emc_on": _result(1.0),
        "accel_0_5_Pid_emc_on": _result(0.9),
        "accel_0_5_SystemStructure_emc_on": _result(0.8),
    }
    rows = controller_table(results, "accel_0_5", PAPER_TABLE_1)
    assert [r["key"] for r in rows] == list(METRIC_KEYS)
    for r in rows:
        assert r["PID_decrease_pct"] == pytest.approx(10.0)
        assert r["DMPC_decrease_pct"] == pytest.approx(20.0)
    sd = next(r for r in rows if r["key"] == "sd_rms")
    assert sd["passive"] == pytest.approx(0.7) and sd["unit"] == "cm"  # 0.007 m in cm
    re_ = next(r for r in rows if r["key"] == "re_rms")
    assert re_["DMPC"] == pytest.approx(0.8 * 0.17)  # mm
    assert re_["paper_DMPC_decrease_pct"] == pytest.approx(100 * (0.1542 - 0.1360) / 0.1542)


def test_emc_table_comes_from_the_numbers():
    results = {
        "const_20_Passive_emc_on": _result(1.5, uef=300.0),
        "const_20_Passive_emc_off": _result(1.0, uef=100.0),
    }
    rows = emc_table(results, ["Passive"])
    re_ = next(r for r in rows if r["metric"] == "Relative eccentricity")
    assert re_["change_pct"] == pytest.approx(50.0)
    uef = next(r for r in rows if r["metric"] == "UEF, front left")
    assert uef["change_pct"] == pytest.approx(200.0)
