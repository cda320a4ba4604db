"""report.md of the paper study: a reduced quick study on the project's SSP writes every table,
figure and finding; each finding's verdict follows the data it rests on (synthetic results)."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from conftest import SSP_DIR

from orchestrator.study.metrics import METRIC_KEYS
from orchestrator.study.paper.findings import CONST, DECEL, findings, verdict
from orchestrator.study.paper.jobs import jobs_for, paper_study
from orchestrator.study.paper.report import FIGURES
from orchestrator.study.paper.tables import PAPER_TABLE_1, PAPER_TABLE_2, controller_table

VERDICTS = {"holds", "partly", "does not hold"}


def test_a_reduced_quick_study_writes_every_table_figure_and_finding(tmp_path):
    # the fewest, shortest runs that still make every figure and check every claim
    report = paper_study(SSP_DIR / "IwmEv.ssp", tmp_path, quick=True, span=0.1, workers=2,
                         scenarios=["const_5", "decel_5_0", "fishhook_20"])  # fmt: skip
    assert report["status"] == "ok"
    md = (tmp_path / "report.md").read_text()
    titles = ("Table 2: constant 20 m/s", "Table 1: uniform acceleration 0–5 m/s", "EMC on against EMC off",
              "Fishhook at 20 m/s", "Supplementary: PID / DMPC")  # fmt: skip
    for title in titles:
        assert title in md and title in (tmp_path / "tables.md").read_text()
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", md)
    assert sorted(links) == sorted(FIGURES)
    for name in links:
        assert (tmp_path / name).stat().st_size > 10_000  # a PNG with content
    # the findings table: one row per claim, each with a verdict and its numbers
    rows = [line for line in md.splitlines() if re.match(r"\| \d+ \|", line)]
    assert len(rows) == len(report["findings"]) == 9
    assert {f["verdict"] for f in report["findings"]} <= VERDICTS
    for f, line in zip(report["findings"], rows, strict=True):
        assert f"**{f['verdict']}**" in line and re.search(r"\d\.\d+ (%|mm)", line)
    # the supplementary table covers the scenarios outside Tables 1-2
    assert re.search(r"\| const_5 \|.* / .*%", md) and "| decel_5_0 |" in md and "| fishhook_20 |" in md
    assert "Where our model and the paper disagree" in md and "RE (front left, with UEF) peaks at" in md
    assert "How much the 0–5 m/s body acceleration deteriorates" in md
    saved = json.loads((tmp_path / "tables.json").read_text())
    assert len(saved["runs"]) == 22 and len(list((tmp_path / "runs").glob("*.parquet"))) == 22
    assert (tmp_path / "findings.md").read_text().count("**") == 2 * 9


# -- synthetic results: the findings' verdicts follow the numbers -------------------------------
BASE = dict(zip(METRIC_KEYS, (0.6, 0.005, 400.0, 0.003, 0.004, 1e-4), strict=True))


def _run(scale: dict | None = None, uef=200.0, peak_t=2.0, lateral=1.0) -> dict:
    metrics = {k: v * (scale or {}).get(k, 1.0) for k, v in BASE.items()}
    metrics.update(yaw_rate_rms=0.1 * lateral, sideslip_rms=0.002 * lateral, rcf_max=0.3 * lateral)
    t = np.linspace(0.0, 4.0, 401)
    rec = pd.DataFrame(
        {
            "uef_fl.force": uef * np.sign(np.sin(7 * t) + 1e-9),
            "vehicle.ecc_fl": np.exp(-((t - peak_t) ** 2) / 0.01),
            "vehicle.rcf": 0.1 * lateral * np.ones_like(t),
        },
        index=t,
    )
    return {"status": "ok", "metrics": metrics, "recording": rec, "window": (0.0, 4.0)}


def _study(**alter) -> dict:
    """Passive with and without UEF in every scenario, as the paper describes it."""
    res = {}
    speeds = {n: i + 1 for i, n in enumerate(CONST)}
    for n, k in speeds.items():
        res[f"{n}_Passive_emc_off"] = _run({"re_rms": k}, uef=100.0 * k)
        res[f"{n}_Passive_emc_on"] = _run({"re_rms": 2 * k, "bva_rms": 1.01, "tdl_rms": 0.98}, uef=250.0 * k)
    for names, worst in ((("accel_0_5", "accel_5_10"), "accel_0_5"), (DECEL, "decel_5_0")):
        for n in names:
            rise = 2.0 if n == worst else 1.3
            res[f"{n}_Passive_emc_off"] = _run()
            res[f"{n}_Passive_emc_on"] = _run({"re_rms": rise, "bva_rms": rise}, peak_t=2.0)
    res["fishhook_20_Passive_emc_off"] = _run()
    res["fishhook_20_Passive_emc_on"] = _run({"bva_rms": 1.02})
    res.update(alter)
    return res


def _verdicts(res, t1=(), t2=()) -> list[str]:
    return [f["verdict"] for f in findings(res, list(t1), list(t2))[:6]]


def test_the_paper_as_described_holds_and_each_verdict_flips_with_its_data():
    assert _verdicts(_study()) == ["holds"] * 6
    # 3.1: the EMC also moves body acceleration by 10 % at 20 m/s -> only the RE/UEF half holds
    on = _run({"re_rms": 8, "bva_rms": 1.1, "tdl_rms": 0.98}, uef=1000.0)
    v = _verdicts(_study(const_20_Passive_emc_on=on))
    assert v[0] == "partly" and v[2] == "holds"
    # 3.1: the tyre load rises with the EMC at 5 m/s -> slightly lower at the other speeds only
    v = _verdicts(
        _study(const_5_Passive_emc_on=_run({"re_rms": 2, "bva_rms": 1.01, "tdl_rms": 1.02}, uef=250.0))
    )
    assert v[1] == "partly" and v[0] == "holds"
    # 3.1: RE and UEF fall from 15 to 20 m/s -> they do not grow with speed
    v = _verdicts(
        _study(const_20_Passive_emc_on=_run({"re_rms": 4, "bva_rms": 1.01, "tdl_rms": 0.98}, uef=500.0))
    )
    assert v[2] == "does not hold"
    # 3.2: the resonance peaks at 2.8 s, outside 1.5-2.5 s -> partly
    v = _verdicts(_study(accel_0_5_Passive_emc_on=_run({"re_rms": 2.0, "bva_rms": 2.0}, peak_t=2.8)))
    assert v[3] == "partly"
    # 3.3: the EMC changes nothing in 5-0 m/s -> neither rise nor worst there
    assert _verdicts(_study(decel_5_0_Passive_emc_on=_run()))[4] == "does not hold"
    # 3.4: the lateral metrics rise 20 % with the EMC -> partly
    v = _verdicts(_study(fishhook_20_Passive_emc_on=_run({"bva_rms": 1.02}, lateral=1.2)))
    assert v[5] == "partly"


def _tables(dmpc: float, pid: float):
    res = {}
    for scen in ("accel_0_5", "const_20"):
        res[f"{scen}_Passive_emc_on"] = _run()
        res[f"{scen}_Pid_emc_on"] = _run(dict.fromkeys(METRIC_KEYS, pid))
        res[f"{scen}_SystemStructure_emc_on"] = _run(dict.fromkeys(METRIC_KEYS, dmpc))
    return controller_table(res, "accel_0_5", PAPER_TABLE_1), controller_table(res, "const_20", PAPER_TABLE_2)


@pytest.mark.parametrize(
    ("dmpc", "pid", "expected"),
    [
        (0.5, 0.9, ["holds", "holds", "holds"]),  # 50 % everywhere: beyond every paper reduction
        (0.88, 0.95, ["holds", "partly", "partly"]),  # 12 %: some paper reductions, not all
        (1.1, 0.9, ["does not hold", "does not hold", "does not hold"]),  # DMPC worse than passive
    ],
)
def test_the_controller_findings_follow_the_tables(dmpc, pid, expected):
    t1, t2 = _tables(dmpc, pid)
    got = [f["verdict"] for f in findings({}, t1, t2)[6:]]
    assert got == expected


def test_verdict_rule():
    assert verdict([True, True]) == "holds"
    assert verdict([True, False]) == "partly"
    assert verdict([False, False]) == "does not hold"


def test_quick_jobs_stop_just_past_each_window_start():
    from fmus.models.scenario import PAPER_SCENARIOS

    jobs = jobs_for(["SystemStructure", "Passive", "Pid"], PAPER_SCENARIOS, span=0.5)
    assert len(jobs) == 13 * 4 + 2
    for j in jobs:
        assert j.stop_time == pytest.approx(PAPER_SCENARIOS[j.scenario].analysis_window()[0] + 0.5)
    assert {j.key for j in jobs if j.scenario == "const_20" and not j.emc} == {
        f"const_20_{v}_emc_off" for v in ("Passive", "Pid", "SystemStructure")
    }
    assert all(j.stop_time is None for j in jobs_for(["Passive"], PAPER_SCENARIOS))


def test_the_study_progress_counts_in_its_unit(capsys):
    from orchestrator.core.progress import Progress

    p = Progress("paper", unit="ms")
    p(1000, 4000, 1.0)  # a quarter of the study's simulated milliseconds
    p.close()
    err = capsys.readouterr().err
    assert "paper:  25 %" in err and "1000/4000 ms" in err


def test_an_unknown_scenario_is_named_before_anything_runs(tmp_path):
    from orchestrator.core.errors import UserError

    with pytest.raises(UserError, match=r"no scenario 'const_99'; scenarios: const_5, const_10"):
        paper_study(SSP_DIR / "IwmEv.ssp", tmp_path, scenarios=["const_99"])
    assert not (tmp_path / "uef").exists()
