"""Every result says how it was made, and a record repeats its run; variants by the names users
know (``Dmpc``), scenarios in the paper's order."""

from __future__ import annotations

import hashlib
import json
import shlex
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import SSP_DIR
from conftest import cli as _cli

from orchestrator.core.errors import SspError, UserError
from orchestrator.core.provenance import rerun_spec
from orchestrator.core.ssp.read import SspArchive, read_system, resolve_variant
from orchestrator.study.scenario_run import ScenarioRun, run

SSP = SSP_DIR / "IwmEv.ssp"
SHORT = 1.2  # s: the const_20 RMS window (1-10 s) is open by then


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_run_with_two_overrides_records_them_and_its_command_repeats_it(tmp_path, capsys):
    out = tmp_path / "run 1"
    sets = ["controller.q_re=2000", "vehicle.road_seed=7"]
    code, stdout, err = _cli(
        capsys, "run", SSP, "--variant", "Dmpc", "--scenario", "const_20", "--stop-time", SHORT,
        *[w for s in sets for w in ("--set", s)], "--out", out,
    )  # fmt: skip
    assert code == 0, err
    assert f"wrote {out}/" in err
    assert stdout.startswith("DMPC (SystemStructure) / const_20 / EMC on: ok")
    assert "overrides: controller.q_re=2000, vehicle.road_seed=7" in stdout
    summary = json.loads((out / "metrics.json").read_text())
    prov = summary["provenance"]
    assert prov["spec"]["overrides"] == sets
    assert prov["spec"]["variant"] == prov["variant"] == "SystemStructure"
    assert (prov["variant_name"], prov["controller"]) == ("Dmpc", "DMPC")
    assert prov["components"]["controller"] == "DmpcController"
    assert prov["spec"]["scenario"] == "const_20" and prov["spec"]["ssp"] == str(SSP.absolute())
    assert prov["spec"]["step_size"] == 1e-3 and prov["spec"]["stop_time"] == SHORT
    assert prov["ssp_sha256"] == _sha(SSP)
    assert prov["tool"] == "iwm-cosim" and prov["version"] and prov["fmpy"]
    # the command in the record, run in a shell as a user would paste it: the same numbers
    words = shlex.split(prov["command"])
    assert words[:2] == ["iwm-cosim", "run"]
    again = subprocess.run(
        [str(Path(sys.executable).parent / "iwm-cosim"), *words[1:], "--json"],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout)["metrics"] == summary["metrics"]
    # and from Python
    assert run(**vars(rerun_spec(summary, ScenarioRun))).metrics == summary["metrics"]


def test_a_record_that_is_not_one_is_refused_by_name():
    with pytest.raises(UserError, match="no provenance.spec"):
        rerun_spec({"metrics": {}}, ScenarioRun)
    with pytest.raises(UserError, match="fields ScenarioRun does not: colour"):
        rerun_spec({"provenance": {"spec": {"colour": "red"}}}, ScenarioRun)


def test_a_run_of_an_exported_archive_says_what_it_was_exported_from(tmp_path, capsys):
    archive = tmp_path / "pid accel.ssp"
    code, _, err = _cli(
        capsys, "export", SSP, "--variant", "Pid", "--scenario", "accel_0_5",
        "--set", "controller.kp_roll=1", "--out", archive,
    )  # fmt: skip
    assert code == 0, err
    with SspArchive(archive) as a:
        assert resolve_variant(a, "Pid") == "SystemStructure"  # its SSD keeps the source's own name
    code, stdout, err = _cli(capsys, "run", archive, "--stop-time", SHORT, "--json")
    assert code == 0, err
    prov = json.loads(stdout)["provenance"]
    origin = prov["exported_from"]
    assert origin["spec"]["variant"] == "Pid" and origin["spec"]["scenario"] == "accel_0_5"
    assert origin["spec"]["overrides"] == ["controller.kp_roll=1"]
    assert origin["ssp_sha256"] == _sha(SSP) and origin["controller"] == "PID"
    assert prov["controller"] == "PID" and prov["ssp_sha256"] == _sha(archive)
    code, stdout, _ = _cli(capsys, "run", archive, "--stop-time", SHORT)
    assert "exported from IwmEv.ssp: PID, scenario accel_0_5, --set controller.kp_roll=1" in stdout
    # the exported case gives the original's numbers, and its own record repeats it
    exported = run(archive, stop_time=SHORT)
    src = origin["spec"]
    original = run(
        SSP, variant=src["variant"], scenario=src["scenario"], overrides=src["overrides"], stop_time=SHORT
    )
    assert exported.metrics == original.metrics
    assert run(**vars(rerun_spec(exported.summary(), ScenarioRun))).metrics == exported.metrics


def test_an_export_is_the_same_bytes_from_any_folder(tmp_path, capsys):
    """The record an exported archive keeps names no local path: the same case exported from two
    copies of the SSP gives the same archive."""
    out = []
    for folder in ("a", "b c"):
        (tmp_path / folder).mkdir()
        shutil.copy(SSP, tmp_path / folder / "IwmEv.ssp")
        out.append(tmp_path / folder / "x.ssp")
        args = ["export", tmp_path / folder / "IwmEv.ssp", "--variant", "Pid", "--scenario", "const_5"]
        assert _cli(capsys, *args, "--out", out[-1])[0] == 0
    assert out[0].read_bytes() == out[1].read_bytes()
    assert str(tmp_path).encode() not in out[0].read_bytes()


def test_rerun_refuses_a_record_whose_ssp_has_changed(tmp_path):
    copy = tmp_path / "IwmEv.ssp"
    shutil.copy(SSP, copy)
    record = run(copy, variant="Passive", scenario="const_20", stop_time=SHORT).summary()
    with copy.open("ab") as f:
        f.write(b"\0")  # a zip with a trailing byte still opens; its hash is not the recorded one
    with pytest.raises(UserError, match=r"not the SSP the record was made with"):
        rerun_spec(record, ScenarioRun)
    assert rerun_spec(record, ScenarioRun, check=False).variant == "Passive"


def test_a_hostile_provenance_annotation_is_a_named_error(tmp_path):
    folder = tmp_path / "ssp"
    zipfile.ZipFile(SSP).extractall(folder)
    ssd = folder / "Pid.ssd"
    text = ssd.read_text()
    bad = (
        '<ssc:Annotation type="org.iwm-cosim.Provenance"><iwm:Provenance>{"spec": [1,</iwm:Provenance>'
        "</ssc:Annotation>"
    )
    ssd.write_text(text.replace("<ssd:Annotations>", "<ssd:Annotations>" + bad, 1))
    with pytest.raises(SspError, match=r"Pid.ssd: org.iwm-cosim.Provenance annotation: not a JSON object"):
        read_system(folder, "Pid")


def test_a_folder_hashes_by_its_files_so_a_copy_hashes_the_same(tmp_path):
    folder = tmp_path / "a"
    zipfile.ZipFile(SSP).extractall(folder)
    shutil.copytree(folder, tmp_path / "b [copy]")
    with SspArchive(folder) as a, SspArchive(tmp_path / "b [copy]") as b:
        assert a.sha256() == b.sha256() != _sha(SSP)
    (folder / "results").mkdir()  # results beside the SSP's files do not count, nor fail it
    (folder / "results" / "big.csv").write_bytes(b"0" * (20 << 20))
    with SspArchive(folder) as a, SspArchive(tmp_path / "b [copy]") as b:
        assert a.sha256() == b.sha256()
    (folder / "Pid.ssd").write_bytes((folder / "Pid.ssd").read_bytes() + b"\n")
    with SspArchive(folder) as a, SspArchive(tmp_path / "b [copy]") as b:
        assert a.sha256() != b.sha256()


def test_the_dmpc_variant_answers_to_its_own_name_and_the_error_lists_both():
    with SspArchive(SSP) as a:
        assert resolve_variant(a, "Dmpc") == resolve_variant(a, "dmpc") == "SystemStructure"
        assert resolve_variant(a, "SystemStructure") == "SystemStructure"
        with pytest.raises(SspError, match=r"variants: SystemStructure \(Dmpc\), Passive, Pid"):
            resolve_variant(a, "Mpc")
        assert read_system(a, "Dmpc").variant == "SystemStructure"


def test_scenarios_are_listed_in_the_papers_order(capsys):
    code, stdout, _ = _cli(capsys, "scenarios", SSP, "--json")
    assert code == 0
    names = [r["name"] for r in json.loads(stdout)["scenarios"]]
    assert names == [
        "const_5", "const_10", "const_15", "const_20",
        "accel_0_5", "accel_5_10", "accel_10_15", "accel_15_20",
        "decel_20_15", "decel_15_10", "decel_10_5", "decel_5_0", "fishhook_20",
    ]  # fmt: skip


@pytest.mark.slow
def test_compare_names_the_controllers_heads_every_column_and_writes_its_folder(tmp_path, capsys):
    out = tmp_path / "cmp"
    code, stdout, err = _cli(
        capsys, "compare", SSP, "--scenario", "const_20", "--variants", "Passive,Dmpc",
        "--stop-time", SHORT, "--out", out,
    )  # fmt: skip
    assert code == 0, err
    head = stdout.splitlines()[1].split()
    assert head[:2] == ["controller", "(variant)"] and head[-1] == "status"
    rows = [ln for ln in stdout.splitlines() if ln.startswith(("passive", "DMPC"))]
    assert rows[0].startswith("passive (Passive)") and rows[1].startswith("DMPC (SystemStructure)")
    assert all(ln.split()[-1] == "ok" for ln in rows)
    report = json.loads((out / "compare.json").read_text())
    assert [r["label"] for r in report["runs"]] == ["passive", "DMPC"]
    assert all(r["provenance"]["ssp_sha256"] == _sha(SSP) for r in report["runs"])
    for name in ("compare_traces.png", "compare_metrics.png"):
        assert (out / name).stat().st_size > 10_000, name


@pytest.mark.slow
def test_a_sweep_records_how_it_was_made_and_a_point_reruns_from_it(tmp_path, capsys):
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        f'ssp = "{SSP}"\nvariant = "Dmpc"\nscenario = "const_20"\nstop_time = {SHORT}\n'
        'set = ["vehicle.road_seed=3"]\n[grid]\n"controller.period" = [0.005, 0.0]\n'
    )
    out = tmp_path / "out"
    code, _, err = _cli(capsys, "sweep", spec, "--workers", "1", "--out", out)
    assert code == 1, err  # a period of 0 (declared min 0, open) the controller refuses: a failed point
    report = json.loads((out / "sweep.json").read_text())
    assert [p["status"] for p in report["points"]] == ["ok", "error"]
    assert set(report["units"]) >= {"bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms"}
    prov = report["provenance"]
    assert prov["sweep_spec"] == str(spec) and prov["grid"] == {"controller.period": [0.005, 0.0]}
    assert (prov["variant"], prov["variant_name"], prov["controller"]) == ("SystemStructure", "Dmpc", "DMPC")
    assert prov["spec"]["overrides"] == ["vehicle.road_seed=3"] and prov["ssp_sha256"] == _sha(SSP)
    assert (out / "sweep.png").stat().st_size > 10_000
    point = report["points"][0]
    base = rerun_spec(prov, ScenarioRun)
    again = run(**vars(base.replace(overrides=(*base.overrides, "controller.period=0.005"))))
    keys = ("bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms")
    assert {k: again.metrics[k] for k in keys} == {k: point[k] for k in keys}


def test_a_sweep_spec_error_names_the_spec_not_set(tmp_path, capsys):
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        f'ssp = "{SSP}"\nscenario = "const_20"\nstop_time = {SHORT}\n[grid]\n"controller.kp" = [1.0]\n'
    )
    code, _, err = _cli(capsys, "sweep", spec, "--workers", "1")
    assert code == 2 and "--set" not in err
    assert f"sweep spec {spec}: grid controller.kp=1.0: unknown parameter controller.kp" in err
    spec.write_text(f'ssp = "{SSP}"\nset = ["controller.q_rf=1"]\n[grid]\n"controller.q_re" = [1.0]\n')
    code, _, err = _cli(capsys, "sweep", spec, "--workers", "1")
    assert code == 2 and "--set" not in err and f"sweep spec {spec}: set controller.q_rf=1" in err
    assert "did you mean q_re" in err


def test_titles_say_controller_scenario_emc_coupling_and_overrides():
    from orchestrator.study.variants import controller_label, run_title

    assert run_title("DMPC", "const_20", True) == "DMPC · const_20 · EMC on"
    title = run_title("PID", None, False, ("controller.kp_roll=1",), coupling="zoh")
    assert title == "PID · (no scenario) · EMC off · zoh coupling · controller.kp_roll=1"
    assert controller_label({"vehicle": "VehicleRoad"}) == "passive"
    assert controller_label({"controller": "SkyhookController"}) == "SkyhookController"


def test_the_papers_report_names_the_ssp_hash_and_versions():
    from orchestrator.study.paper.report import study_provenance

    record = {
        "spec": {"ssp": "/x/IwmEv.ssp"},
        "ssp_sha256": "ab" * 32,
        "tool": "iwm-cosim",
        "version": "0.1.0",
    }
    made = study_provenance("/x/IwmEv.ssp", {"a": {"provenance": dict(record, commit="c0ffee" * 6)}})
    assert made["record"]["ssp_sha256"] == "ab" * 32 and made["record"]["ssp"] == "/x/IwmEv.ssp"
    assert made["text"] == " (sha256 abababababab), iwm-cosim 0.1.0, commit c0ffeec0ff"
    assert study_provenance("s", {"a": {"status": "failed"}})["text"] == ""
