"""``iwm-cosim params`` and :mod:`orchestrator.core.parameters`: every parameter a run uses, with
its value, unit, default, range and where the value comes from; and the names a mistyped
component or parameter is told it may have meant."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import cli as _cli
from conftest import one_json as _one_json
from fmpy import read_model_description
from fmpy.model_description import ModelVariable, SimpleType
from lxml import etree

from orchestrator.cli import main
from orchestrator.core import parameters as core_params
from orchestrator.core.errors import UserError
from orchestrator.core.simulation import RunSpec
from orchestrator.core.ssp.read import NS, SspArchive, read_parameter_set
from orchestrator.core.values import ParameterValue

VARIANTS = ("SystemStructure", "Pid", "Passive")


def _params(capsys, *argv) -> dict:
    code, out, err = _cli(capsys, "params", *argv, "--json")
    assert code == 0, err
    report = _one_json(out)
    assert report["status"] == "ok"
    return report


def _rows(report: dict) -> dict[tuple[str, str], dict]:
    rows = {(r["component"], r["name"]): r for r in report["parameters"]}
    assert len(rows) == len(report["parameters"])  # each parameter once
    return rows


def _bindings(archive: SspArchive, variant: str) -> dict[str, tuple[str, dict]]:
    """Component -> (its FMU, parameter -> (value, unit, source) as its SSD binds them), read from
    the SSD's XML and the SSV files it names (a later binding overrides an earlier one)."""
    root = etree.fromstring(archive.read(f"{variant}.ssd"))
    out = {}
    for comp in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
        name, bound = comp.get("name"), {}
        inline_source = f"{variant}.ssd (inline parameters of {name!r})"
        for binding in comp.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            ssv = binding.get("source")
            if ssv is not None:
                assert ssv.startswith("resources/parameters/")
                for p in read_parameter_set(archive, ssv).parameters:
                    bound[p.name] = (p.value, p.unit, ssv)
            path = "ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter"
            for p in binding.iterfind(path, NS):  # inline: as written in the SSD
                (typed,) = p
                value = float(typed.get("value")) if etree.QName(typed).localname == "Real" else None
                bound[p.get("name")] = (value, typed.get("unit"), inline_source)
        out[name] = (comp.get("source"), bound)
    return out


@pytest.fixture(scope="module")
def model_units(ssp, tmp_path_factory) -> dict[str, dict[str, str]]:
    """FMU member -> variable -> its unit, from each FMU's own modelDescription.xml."""
    folder = tmp_path_factory.mktemp("fmus")
    out = {}
    with SspArchive(ssp) as archive:
        for member in (n for n in archive.names() if n.endswith(".fmu")):
            path = folder / member.rsplit("/", 1)[-1]
            path.write_bytes(archive.read(member))
            out[member] = {v.name: v.unit or "" for v in read_model_description(str(path)).modelVariables}
    return out


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_parameter_an_ssv_binds_is_listed_with_its_value_source_and_unit(
    capsys, ssp, model_units, variant
):
    report = _params(capsys, ssp, "--variant", variant)
    assert report["variant"] == variant and report["scenario"] is None
    rows = _rows(report)
    with SspArchive(ssp) as archive:
        bindings = _bindings(archive, variant)
    assert [c["component"] for c in report["components"]] == list(bindings)  # SSD order
    assert [r["component"] for r in report["parameters"]] == sorted(
        (r["component"] for r in report["parameters"]), key=list(bindings).index
    )
    for comp, (fmu, bound) in bindings.items():
        assert bound, comp
        for name, (value, unit, source) in bound.items():
            row = rows[(comp, name)]
            if value is not None:  # typed as the SSV's value
                assert row["value"] == pytest.approx(value), (comp, name)
                assert type(row["value"]) is type(value), (comp, name)
            assert row["source"] == source, (comp, name)
            assert row["unit"] == model_units[fmu][name], (comp, name)
            assert row["unit"] == (unit or ""), (comp, name)  # the SSV's unit is the FMU's
    inline = [r for r in report["parameters"] if "inline" in r["source"]]
    assert bool(inline) == (variant == "Passive")  # Passive ties the actuator force inputs off
    assert all(r["causality"] == "input" and r["value"] == 0.0 for r in inline)
    for row in report["parameters"]:  # every row: described, with a source
        assert set(row) >= {"type", "default", "min", "max", "description"}
        assert row["description"] and row["source"]


def test_a_set_override_is_the_value_and_names_its_source(capsys, ssp):
    rows = _rows(_params(capsys, ssp, "--set", "controller.q_re=2000", "--set", "vehicle.road_seed=7"))
    q_re = rows[("controller", "q_re")]
    assert q_re["value"] == 2000.0 and isinstance(q_re["value"], float)
    assert q_re["source"] == "--set controller.q_re=2000"
    assert q_re["default"] != 2000.0  # the FMU's own start value, kept apart
    seed = rows[("vehicle", "road_seed")]
    assert seed["value"] == 7 and seed["type"] == "Integer" and seed["source"].startswith("--set ")
    assert rows[("controller", "q_sd")]["source"] == "resources/parameters/DmpcController.ssv"


def test_a_scenario_gives_its_values_with_the_scenario_as_source(capsys, ssp):
    report = _params(capsys, ssp, "--scenario", "const_20")
    assert report["scenario"] == "const_20"
    rows = _rows(report)
    member = "resources/scenarios/const_20.ssv"
    with SspArchive(ssp) as archive:
        scenario = read_parameter_set(archive, member).parameters
    assert scenario
    for p in scenario:
        row = rows[("vehicle", p.name)]
        assert row["value"] == pytest.approx(p.value) and row["source"] == member, p.name
    assert rows[("vehicle", "v_start")]["value"] == 20.0
    assert rows[("vehicle", "m_c")]["source"] == "resources/parameters/VehicleRoad.ssv"


def test_text_output_has_a_block_per_component_and_aligned_lines_with_units(capsys, ssp):
    code, out, err = _cli(capsys, "params", ssp, "--set", "controller.q_re=2000")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("SystemStructure / (no scenario): ")
    for header in ("vehicle (VehicleRoad.fmu)", "uef_fl (PmsmUef.fmu)", "controller (DmpcController.fmu)"):
        assert header in lines
    assert all(len(ln) <= 100 for ln in lines), max(lines, key=len)
    assert re.search(r"^  period +0\.005 s +DmpcController\.ssv +≥ 0 Control period ", out, re.M)
    assert re.search(r"^  m_c +720 kg +VehicleRoad\.ssv +≥ 0 Sprung mass ", out, re.M)
    (q_re,) = [ln for ln in lines if ln.startswith("  q_re ")]
    assert re.match(r"  q_re +2000 +--set +\(default 1000\) ≥ 0 Weight", q_re)
    # the README's example lines are the output's
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    example = readme[readme.index("controller (DmpcController.fmu)\n  period") :].split("```")[0]
    assert all(ln in lines for ln in example.strip().splitlines()), example
    code, out, err = _cli(capsys, "params", ssp, "vehicle", "--variant", "Passive")
    assert code == 0, err
    assert re.search(r"^  f_act_fl +0 N +Passive\.ssd \(inline\) +Active suspension force", out, re.M)


def test_help_states_the_rule_for_the_two_optional_positionals(capsys):
    code, out, _ = _cli(capsys, "params", "--help")
    assert code == 0 and "usage: iwm-cosim params" in out and "[SSP] [COMPONENT]" in out
    assert "anything else the" in out and "COMPONENT" in out


def test_the_one_positional_is_the_ssp_if_a_path_else_the_component(capsys, ssp):
    one = _params(capsys, "controller", "--variant", "Pid")  # the default SSP
    assert [c["component"] for c in one["components"]] == ["controller"]
    assert {c["model"] for c in one["components"]} == {"PidController"}
    both = _params(capsys, ssp, "--variant", "Pid", "controller")  # options between the two
    assert both["parameters"] == one["parameters"]
    everything = _params(capsys, ssp, "--variant", "Pid")
    assert len(everything["components"]) == 10


def test_an_unknown_component_exits_2_listing_them_and_suggesting_the_closest(capsys, ssp):
    code, out, err = _cli(capsys, "params", ssp, "contoller", "--json")
    assert code == 2
    (line,) = err.strip().splitlines()
    assert "no component 'contoller' (components: vehicle, uef_fl," in line
    assert line.endswith("did you mean controller?")
    assert _one_json(out)["status"] == "error"
    code, _, err = _cli(capsys, "params", ssp, "--variant", "Passive", "controller")
    assert code == 2 and "no component 'controller'" in err and "drive_rr)" in err


def test_a_mistyped_set_name_suggests_the_real_one(capsys, ssp):
    names = {r["name"] for r in _params(capsys, ssp, "controller")["parameters"]}
    assert "q_re" in names and "q_rf" not in names
    code, _, err = _cli(capsys, "run", ssp, "--set", "controller.q_rf=1")
    assert code == 2
    (line,) = err.strip().splitlines()
    assert "unknown parameter controller.q_rf: DmpcController has no variable 'q_rf'" in line
    assert "; did you mean q_re" in line


def test_the_core_lists_any_ssp_with_a_plain_run_spec(ssp):
    rows = core_params.list_parameters(RunSpec(ssp=ssp, overrides=("drive_fl.v_dc=300",)), "drive_fl")
    assert {r["component"] for r in rows} == {"drive_fl"}
    v_dc = next(r for r in rows if r["name"] == "v_dc")
    assert v_dc["value"] == 300.0 and v_dc["unit"] == "V" and v_dc["source"] == "--set drive_fl.v_dc=300"
    with pytest.raises(UserError, match=r"no component 'drive'.*; did you mean drive_"):
        core_params.list_parameters(RunSpec(ssp=ssp), "drive")


def test_declared_types_ranges_and_calculated_parameters():
    length = SimpleType(name="Length", type="Real", unit="m", min="0", max="2", description="a length")
    variables = [
        ModelVariable(name="x", type="Real", causality="parameter", variability="fixed", start="1.5"),
        ModelVariable(name="k", type="Integer", causality="calculatedParameter", start="3", min="1"),
        ModelVariable(name="y", type="Real", causality="output"),
        ModelVariable(name="u", type="Real", causality="input", start="0"),
    ]
    variables[0].declaredType = length
    bound = {"u": ParameterValue("c", "u", 0.25, "A!b.ssv")}
    rows = core_params._rows("c", variables, bound, lambda origin: origin.split("!", 1)[1])
    x, k, u = rows  # the output is no parameter; the input is listed because it is bound
    assert (x["unit"], x["min"], x["max"], x["description"], x["default"]) == ("m", 0.0, 2.0, "a length", 1.5)
    assert x["source"] == core_params.FMU_DEFAULT and x["value"] == 1.5
    assert (k["causality"], k["source"], k["value"], k["min"], k["max"]) == (
        "calculatedParameter",
        core_params.CALCULATED,
        3,
        1,
        None,
    )
    assert (u["name"], u["value"], u["default"], u["source"]) == ("u", 0.25, 0.0, "b.ssv")


def test_every_table_range_is_the_fmus_declared_min_and_max_and_params_shows_it(capsys, ssp):
    """The FMUs declare each parameter table's range as FMI min/max (inclusive: an open end is the
    end itself; an Integer's the integers inside), so a host can check a value before it is set."""
    from conftest import built_fmu

    from fmus.models.dmpc import DMPC_CONTROLLER_PARAMETERS
    from fmus.models.drive_params import DPCC_DRIVE_PARAMETERS
    from fmus.models.pid import PID_CONTROLLER_PARAMETERS
    from fmus.models.uef import PMSM_UEF_PARAMETERS
    from fmus.models.vehicle_params import VEHICLE_ROAD_PARAMETERS
    from fmus.slaves.base import parameter_limits

    tables = {
        "VehicleRoad": VEHICLE_ROAD_PARAMETERS,
        "PmsmUef": PMSM_UEF_PARAMETERS,
        "DpccDrive": DPCC_DRIVE_PARAMETERS,
        "DmpcController": DMPC_CONTROLLER_PARAMETERS,
        "PidController": PID_CONTROLLER_PARAMETERS,
    }
    declared = 0
    for model, table in tables.items():
        variables = {v.name: v for v in read_model_description(str(built_fmu(model))).modelVariables}
        for p in table.values():
            v = variables[p.name]
            lo, hi = parameter_limits(p)
            cast = float if p.kind == "Real" else int
            assert (None if v.min is None else cast(v.min)) == lo, (model, p.name)
            assert (None if v.max is None else cast(v.max)) == hi, (model, p.name)
            declared += lo is not None or hi is not None
            if p.range is not None and p.kind == "Real":
                assert (lo, hi) == (p.range.lo, p.range.hi)
            if v.start is not None and lo is not None:  # the default is inside
                assert cast(v.start) >= lo, (model, p.name)
    assert declared > 100
    code = main(["params", str(ssp), "controller", "--json"])
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["parameters"]}
    assert code == 0 and rows["horizon"]["min"] == 1 and rows["period"]["min"] == 0.0
