"""The project's SSP: generated sources in ssp/ (never stale), the packed archive, and runs of
the real FMUs (build/fmus, built by `make fmus`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import FMU_DIR, ROOT, built_fmu
from lxml import etree

from orchestrator.core.pack import pack
from orchestrator.core.ssp.parameter_sets import list_scenarios
from orchestrator.core.ssp.read import NS, SspArchive, read_system, validate_document, validate_ssp, variants
from orchestrator.study import sspgen
from orchestrator.study.scenario_run import run

SOURCES = ROOT / "ssp"
SHORT = 1.5  # s of const_20 per run: the RMS window (from 1 s) half a second long, ~2 s wall each


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    for name in ("VehicleRoad", "PmsmUef", "DpccDrive"):
        built_fmu(name)
    return pack(FMU_DIR, tmp_path_factory.mktemp("ssp"), sources=SOURCES, name="IwmEv.ssp")


def test_sources_are_what_the_generator_makes_from_the_fmus():
    for name in ("VehicleRoad", "PmsmUef", "DpccDrive"):
        built_fmu(name)
    files, skipped = sspgen.generate(FMU_DIR)
    assert "Passive.ssd" in files and set(skipped) <= {"SystemStructure", "Pid"}
    stale = sspgen.stale(files, SOURCES)
    assert not stale, f"ssp/ is stale, run `python -m orchestrator.study.sspgen`: {stale}"


def test_every_source_validates_against_the_ssp_schemas():
    paths = sorted([*SOURCES.glob("*.ssd"), *SOURCES.glob("resources/**/*.ssv")])
    kinds = [validate_document(p.read_bytes(), str(p)) for p in paths]
    assert kinds.count("SSD") >= 1 and kinds.count("SSV") >= 3 + 13


def test_paper_scenarios_are_parameter_sets_of_the_vehicle(archive):
    from fmus.models.scenario import PAPER_SCENARIOS, scenario_from_parameters
    from orchestrator.core.ssp.parameter_sets import natural_key

    with SspArchive(archive) as a:
        names = list_scenarios(a)
        assert names == sorted(PAPER_SCENARIOS, key=natural_key)  # const_5 before const_10
        from orchestrator.core.ssp.parameter_sets import scenario_binding

        for name in names:
            params = {p.name: p.value for p in scenario_binding(a, name).parameters}
            assert scenario_from_parameters(params) == PAPER_SCENARIOS[name]


def _structure(ssd: Path) -> tuple[bytes, etree._Element | None]:
    """The SSD without its controller component, controller connections and variant name."""
    root = etree.fromstring(ssd.read_bytes(), etree.XMLParser(remove_blank_text=True))
    for attr in ("name", "description"):
        root.attrib.pop(attr, None)
    controller = None
    for comp in list(root.iter(f"{{{NS['ssd']}}}Component")):
        if comp.get("name") == "controller":
            controller = comp
            comp.getparent().remove(comp)
        elif comp.get("name") == "vehicle":  # what the controller feeds, or Passive's tie-off of it
            for c in comp.findall("ssd:Connectors/ssd:Connector", NS):
                if c.get("name").startswith("f_act_"):
                    c.getparent().remove(c)
            for b in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                if b.find("ssd:ParameterValues", NS) is not None:
                    b.getparent().remove(b)
    for conn in list(root.iter(f"{{{NS['ssd']}}}Connection")):
        if "controller" in (conn.get("startElement"), conn.get("endElement")):
            conn.getparent().remove(conn)
    for entry in list(root.iter(f"{{{NS['iwm']}}}Component")):  # its place in the ExecutionOrder
        if entry.get("name") == "controller":
            entry.getparent().remove(entry)
    units = root.find("ssd:Units", NS)
    if units is not None:
        root.remove(units)  # a controller brings its own units
    return etree.tostring(root, method="c14n"), controller


def test_variants_differ_only_in_the_controller():
    ssds = {p.stem: p for p in SOURCES.glob("*.ssd")}
    assert "Passive" in ssds
    base, none = _structure(ssds["Passive"])
    assert none is None
    for name, path in ssds.items():
        rest, controller = _structure(path)
        assert rest == base, f"{name}.ssd differs from Passive.ssd beyond its controller"
        if name != "Passive":
            assert controller is not None and controller.get("source").endswith(
                {"SystemStructure": "DmpcController.fmu", "Pid": "PidController.fmu"}[name]
            )


def test_declared_order_puts_each_drive_before_its_uef_and_the_controller_before_the_vehicle(archive):
    for variant in variants(SspArchive(archive)):
        system = read_system(archive, variant)
        order = system.order
        assert order is not None and sorted(order) == sorted(c.name for c in system.components)
        pos = {n: i for i, n in enumerate(order)}
        for c in ("fl", "fr", "rl", "rr"):
            assert pos[f"drive_{c}"] < pos[f"uef_{c}"] < pos["vehicle"]
        assert order[-1] == "vehicle"
        if "controller" in pos:
            assert pos["controller"] == len(order) - 2


def test_wiring_connectors_and_units(archive):
    system = read_system(archive, "Passive")
    names = [c.name for c in system.components]
    corners = ("fl", "fr", "rl", "rr")
    assert names == ["vehicle", *(f"uef_{c}" for c in corners), *(f"drive_{c}" for c in corners)]
    assert {c.source for c in system.components} == {
        "resources/VehicleRoad.fmu",
        "resources/PmsmUef.fmu",
        "resources/DpccDrive.fmu",
    }
    for comp in system.components:
        assert (
            comp.bindings[0].origin.rsplit("!", 1)[1] == f"resources/parameters/{Path(comp.source).stem}.ssv"
        )
        # Passive ties the vehicle's f_act_<c> off: no connectors, an inline binding of 0 instead
        tie = [(p.name, p.value) for b in comp.bindings[1:] for p in b.parameters]
        assert tie == ([(f"f_act_{c}", 0.0) for c in corners] if comp.name == "vehicle" else [])
        assert not any(n.startswith("f_act_") for n in comp.connectors)
        for c in comp.connectors.values():
            assert c.type == "Real" and c.unit in system.units, (comp.name, c)
    assert system.units["N"] == {"kg": "1", "m": "1", "s": "-2"}
    links = {(k.start_element, k.start_connector, k.end_element, k.end_connector) for k in system.connections}
    for c in corners:
        assert ("vehicle", f"ecc_{c}", f"uef_{c}", "ecc") in links
        assert (f"uef_{c}", "force", "vehicle", f"f_uef_{c}") in links
        assert (f"uef_{c}", "stiffness", "vehicle", f"k_uef_{c}") in links
        for out, inp in (("dforce_de", "k1"), ("d2force_de2", "k2"), ("d3force_de3", "k3")):
            assert (f"uef_{c}", out, "vehicle", f"{inp}_uef_{c}") in links
        assert (f"uef_{c}", "ecc_eval", "vehicle", f"ecc_uef_{c}") in links
        assert (f"drive_{c}", "torque", "vehicle", f"torque_{c}") in links
        assert ("vehicle", f"omega_{c}", f"drive_{c}", "omega") in links
        assert all((f"drive_{c}", s, f"uef_{c}", s) in links for s in ("i_a", "i_b", "i_c", "theta_e"))
    assert len(links) == 4 * 15 and not any("f_act" in k[3] for k in links)
    assert (system.start_time, system.step_size) == (0.0, 1e-3) and system.stop_time > 0


def test_packed_archive_validates_and_is_reproducible(archive, tmp_path):
    checked = validate_ssp(archive)
    assert any(c.endswith("!Passive.ssd") for c in checked)
    with SspArchive(archive) as a:
        assert "Passive" in variants(a)
        assert {"resources/VehicleRoad.fmu", "resources/PmsmUef.fmu", "resources/DpccDrive.fmu"} <= set(
            a.names()
        )
    again = pack(FMU_DIR, tmp_path, sources=SOURCES, name="IwmEv.ssp")
    assert again.read_bytes() == archive.read_bytes()


@pytest.fixture(scope="module")
def passive_run(archive):
    return run(archive, variant="Passive", scenario="const_20", stop_time=SHORT).raise_for_status()


def test_passive_const_20_runs_end_to_end(passive_run):
    r = passive_run
    assert r.status == "ok" and r.steps == round(SHORT / 1e-3)
    assert r.order[-1] == "vehicle"
    pos = {n: i for i, n in enumerate(r.order)}
    assert all(pos[f"drive_{c}"] < pos[f"uef_{c}"] for c in ("fl", "fr", "rl", "rr"))
    for key in ("bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms"):
        assert math.isfinite(r.metrics[key]) and r.metrics[key] > 0, key
    assert set(r.metrics["corners"]) == {"fl", "fr", "rl", "rr"}
    df = r.recording
    assert df.attrs["units"]["vehicle.az"] == "m/s2" and df.attrs["units"]["uef_fl.force"] == "N"
    assert np.all(np.isfinite(df.to_numpy()))
    # the vehicle drives at the scenario's 20 m/s: the UEF is fed by a moving motor
    assert r.metrics["re_rms"] < 0.8e-3  # inside the air gap


def test_emc_raises_the_relative_eccentricity(archive, passive_run):
    off = run(archive, variant="Passive", scenario="const_20", stop_time=SHORT, emc=False).raise_for_status()
    on = passive_run
    # the UEF is a negative stiffness of about half the bearing's: RE grows about 2.5x at 20 m/s
    assert on.metrics["re_rms"] > 1.5 * off.metrics["re_rms"]
    # EMC off still computes and records the UEF, from the smaller eccentricity
    assert np.abs(off.recording["uef_fl.force"]).max() > 0
    assert np.abs(off.recording["uef_fl.force"]).max() < np.abs(on.recording["uef_fl.force"]).max()


def test_project_run_is_bit_identical(archive):
    a = run(archive, variant="Passive", scenario="const_20", stop_time=0.1).raise_for_status().recording
    b = run(archive, variant="Passive", scenario="const_20", stop_time=0.1).raise_for_status().recording
    assert a.to_numpy().tobytes() == b.to_numpy().tobytes()
