"""The FMU build layer: complete model descriptions, unique bundles, in-process loading."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import pytest
from conftest import FmuRunner, discarded_step_log
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmus.build import FMUS, FmuSpec, available, build_fmu, bundle_name

FIXTURES = Path(__file__).parent / "fixtures"
TOY = FmuSpec("ToyGain", "toy_gain", "ToyGain", FIXTURES)


@pytest.fixture(scope="module")
def toy_fmu(tmp_path_factory) -> Path:
    return build_fmu(TOY, tmp_path_factory.mktemp("toy"))


def test_toy_fmu_validates_with_units_and_structure(toy_fmu):
    assert validate_fmu(str(toy_fmu)) == []
    md = read_model_description(str(toy_fmu))
    units = {u.name for u in md.unitDefinitions}
    assert {"m", "s", "1"} <= units
    for v in md.modelVariables:
        assert v.description, v.name
        assert v.unit in units, v.name
    outputs = {u.variable.name: u for u in md.outputs}
    assert [d.name for d in outputs["y"].dependencies] == ["u"]
    assert outputs["x"].dependencies == []
    assert {u.variable.name for u in md.initialUnknowns} == {"x", "y"}
    assert float(md.defaultExperiment.stepSize) == pytest.approx(1e-3)


def test_bundle_is_self_contained_and_uniquely_named(toy_fmu):
    names = zipfile.ZipFile(toy_fmu).namelist()
    package = bundle_name(TOY)
    assert f"resources/{package}/slaves/base.py" in names
    assert f"resources/{package}/models/__init__.py" in names
    assert "resources/requirements.txt" in names
    assert zipfile.ZipFile(toy_fmu).read("resources/slavemodule.txt").decode().strip() == f"{package}_fmu"
    # the name changes with the bundled content
    assert bundle_name(TOY) == package
    assert bundle_name(FmuSpec("Other", "toy_gain", "ToyGain", FIXTURES)) != package


def test_feedthrough_is_immediate_and_state_advances(toy_fmu):
    run = FmuRunner(toy_fmu, "a").init(gain=3.0, tau=0.5)
    try:
        run.set(u=2.0)
        assert run.get("y") == 6.0  # same communication point, before any doStep
        for _ in range(10):
            run.step(0.01)
        expected = 2.0 * (1 - (1 - 0.01 / 0.5) ** 10)
        assert run.get("x") == pytest.approx(expected, rel=1e-12)
    finally:
        run.free()


def test_two_instances_are_independent_and_repeat_instantiation_works(toy_fmu, tmp_path):
    from fmpy import extract

    unzipdir = extract(str(toy_fmu), str(tmp_path / "x"))
    a = FmuRunner(toy_fmu, "a", unzipdir).init()
    b = FmuRunner(toy_fmu, "b", unzipdir).init(gain=-1.0)
    try:
        a.set(u=1.0)
        b.set(u=5.0)
        assert (a.get("y"), b.get("y")) == (2.0, -5.0)
    finally:
        a.free()
        b.free()
    for i in range(50):
        FmuRunner(toy_fmu, f"i{i}", unzipdir).init().free()


def test_refused_input_names_the_variable_and_fails_the_step(toy_fmu):
    # u = nan is refused and logged (pythonfmu cannot return an error status there)
    out = discarded_step_log(FmuRunner(toy_fmu, "nan").init(), nan_output="y", u=math.nan)
    assert "[ERROR] nan (ToyGain): input 'u' set to nan, not a finite number" in out


def test_invalid_parameter_fails_the_first_step(toy_fmu):
    log = discarded_step_log(FmuRunner(toy_fmu, "neg").init(tau=-1.0))
    assert "invalid parameters: ValueError: tau must be positive, got -1.0" in log


def test_every_project_fmu_is_registered():
    assert set(FMUS) == {"PmsmUef", "DpccDrive", "VehicleRoad", "DmpcController", "PidController"}
    for spec in available():
        assert spec.source.exists()


def test_the_physics_modules_import_each_other_without_cycles():
    """fmus/models is layered (motor <- uef <- drive, vertical <- vehicle, ...): no module imports
    one that imports it back, not even lazily inside a function."""
    import ast
    import graphlib

    models = Path(__file__).resolve().parents[1] / "fmus" / "models"
    names = {p.stem for p in models.glob("*.py")}
    sorter = graphlib.TopologicalSorter()
    for path in models.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps |= {node.module} if node.module else {a.name for a in node.names}
        sorter.add(path.stem, *sorted(deps & names))
    sorter.prepare()  # raises CycleError naming the cycle
