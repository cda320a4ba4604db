"""The command line on the project's own SSP: metric windows said, units shown, --set per variant."""

from __future__ import annotations

import json

from conftest import SSP_DIR
from conftest import cli as _cli

SSP = SSP_DIR / "IwmEv.ssp"


def test_a_run_before_the_scenarios_window_has_no_metrics_and_says_so(capsys):
    code, out, err = _cli(capsys, "run", SSP, "--variant", "Passive", "--scenario", "const_20",
                          "--stop-time", "0.5", "--json")  # fmt: skip
    assert code == 0
    report = json.loads(out)
    assert report["metrics"] == {} and report["window"] is None
    assert report["scenario_window"] == [1.0, 10.0]
    assert "no metrics" in report["window_note"] and "note:" in err and "1-10 s" in err


def test_a_short_run_reports_the_part_of_the_window_it_covers(capsys):
    code, out, err = _cli(capsys, "run", SSP, "--variant", "Passive", "--scenario", "const_20",
                          "--stop-time", "1.2")  # fmt: skip
    assert code == 0
    assert "metrics over 1-1.2 s (scenario's RMS window 1-10 s)" in out
    assert "bva_rms" in out and "m/s2" in out and "re_rms" in out  # units beside the values
    assert "note:" in err and "the part of the scenario's RMS window (1-10 s)" in err


def test_compare_applies_a_controller_setting_to_the_variants_that_have_one(capsys):
    code, out, err = _cli(capsys, "compare", SSP, "--scenario", "const_20", "--variants", "Passive,Pid",
                          "--stop-time", "1.1", "--set", "controller.u_max=1500", "--json")  # fmt: skip
    assert code == 0, err
    report = json.loads(out)
    assert [r["status"] for r in report["runs"]] == ["ok", "ok"]
    assert report["units"]["bva_rms"] == "m/s2" and report["units"]["tdl_rms"] == "N"
    assert "--set controller.u_max=1500 not applied to Passive" in err
    code, _, err = _cli(capsys, "compare", SSP, "--scenario", "const_20", "--variants", "Passive",
                        "--stop-time", "1.1", "--set", "controller.u_max=1500")  # fmt: skip
    assert code == 2 and "no compared variant has a component 'controller'" in err


def test_a_sweep_that_ends_before_the_window_is_refused_up_front(capsys, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(f'ssp = "{SSP}"\nvariant = "Passive"\nscenario = "const_20"\nstop_time = 0.5\n'
                    '[grid]\n"vehicle.road_seed" = [1, 2]\n')  # fmt: skip
    code, _, err = _cli(capsys, "sweep", spec)
    assert code == 2
    assert "stop time 0.5 s ends before the scenario's RMS window (1-10 s) opens" in err


def test_the_project_ssp_and_its_fmus_validate_strictly(capsys):
    code, out, err = _cli(capsys, "validate", "--strict", SSP, "--json")
    assert code == 0, err
    (result,) = json.loads(out)["results"]
    assert result["ok"] and not result["warnings"] and not result["errors"]
    fmus = [c for c in result["checked"] if c.endswith(".fmu")]
    assert {f.rsplit("/", 1)[-1] for f in fmus} == {
        "VehicleRoad.fmu", "PmsmUef.fmu", "DpccDrive.fmu", "DmpcController.fmu", "PidController.fmu"
    }  # fmt: skip
