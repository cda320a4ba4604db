"""The ``PmsmUef`` FMU (fmus/slaves/pmsm_uef.py), loaded from build/fmus with fmpy."""

from __future__ import annotations

import math

import pytest
from conftest import FmuRunner, checked_model_description, discarded_step_log, fmu_fixtures

from fmus.models.motor import MotorGeometry
from fmus.models.uef import UefModel

INPUTS = ["ecc", "i_a", "i_b", "i_c", "theta_e"]
OUTPUTS = [
    "force",
    "stiffness",
    "dforce_de",
    "d2force_de2",
    "d3force_de3",
    "force_x",
    "eps",
    "clamped",
    "ecc_eval",
]
POINT = dict(ecc=2.5e-4, i_a=40.0, i_b=-65.0, i_c=25.0, theta_e=1.1)


fmu, unzipdir = fmu_fixtures("PmsmUef", "pmsm_uef")


@pytest.fixture
def run(fmu, unzipdir):
    runner = FmuRunner(fmu, "uef_fl", unzipdir).init()
    yield runner
    runner.free()


def test_validates_with_units_descriptions_and_dependencies(fmu):
    md = checked_model_description(fmu)
    assert md.modelName == "PmsmUef"
    assert [v.name for v in md.modelVariables if v.causality == "input"] == INPUTS
    outputs = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert set(outputs) == set(OUTPUTS)
    for name in ("force", "stiffness", "dforce_de", "d2force_de2", "d3force_de3", "force_x"):
        assert sorted(outputs[name]) == sorted(INPUTS)
    assert outputs["eps"] == ["ecc"] and outputs["clamped"] == ["ecc"] and outputs["ecc_eval"] == ["ecc"]
    params = {v.name for v in md.modelVariables if v.causality == "parameter"}
    table_a1 = {"slots", "pole_pairs", "r_stator", "r_rotor", "mu_r", "remanence", "parallel_branches"}
    table_a1 |= {
        "magnet_arc_ratio",
        "turns_per_coil",
        "slot_opening",
        "magnet_thickness",
        "axial_length",
        "air_gap",
    }
    assert table_a1 | {"n_angle", "n_harmonics"} <= params


def test_outputs_equal_the_model_object(run):
    run.set(**POINT)
    got = dict(zip(OUTPUTS, run.get(*OUTPUTS), strict=True))
    expected = UefModel(MotorGeometry()).evaluate(*POINT.values())
    for name in OUTPUTS:
        assert got[name] == float(getattr(expected, name)), name
    assert got["clamped"] == 0.0 and got["ecc_eval"] == POINT["ecc"] and got["dforce_de"] == got["stiffness"]


def test_stiffness_is_the_derivative_of_the_force(run):
    h = 1e-7
    forces = []
    for e in (POINT["ecc"] - h, POINT["ecc"] + h):
        run.set(**{**POINT, "ecc": e})
        forces.append(run.get("force"))
    run.set(**POINT)
    assert run.get("stiffness") == pytest.approx((forces[1] - forces[0]) / (2 * h), rel=0.01)


def test_derivative_outputs_are_the_characteristics_derivatives(run):
    """d2force_de2 and d3force_de3 against central differences of the FMU's own stiffness."""
    h = 2e-6
    ks = []
    for e in (POINT["ecc"] - h, POINT["ecc"], POINT["ecc"] + h):
        run.set(**{**POINT, "ecc": e})
        ks.append(run.get("stiffness"))
    run.set(**POINT)
    d2, d3 = run.get("d2force_de2", "d3force_de3")
    assert d2 == pytest.approx((ks[2] - ks[0]) / (2 * h), rel=1e-4)
    assert d3 == pytest.approx((ks[2] - 2 * ks[1] + ks[0]) / h**2, rel=1e-3)


def test_beyond_the_air_gap_the_characteristic_is_reported_at_its_edge(run):
    gap = MotorGeometry().air_gap
    run.set(**{**POINT, "ecc": -2 * gap})
    beyond = dict(zip(OUTPUTS, run.get(*OUTPUTS), strict=True))
    run.set(**{**POINT, "ecc": -gap})
    edge = dict(zip(OUTPUTS, run.get(*OUTPUTS), strict=True))
    assert beyond["ecc_eval"] == -gap and beyond["stiffness"] == 0.0  # the held force's derivative
    for name in ("force", "dforce_de", "d2force_de2", "d3force_de3"):
        assert beyond[name] == edge[name] and beyond[name] != 0.0, name  # the characteristic at -gap
    assert edge["dforce_de"] == edge["stiffness"]  # one-sided from inside at the edge itself


def test_feedthrough_is_immediate_and_step_keeps_no_state(run):
    run.set(ecc=1e-4)
    first = run.get("force")
    run.set(ecc=-1e-4)  # same communication point, before any doStep
    assert run.get("force") < 0 < first
    run.set(ecc=1e-4)
    assert run.get("force") == first
    run.step(1e-3)
    run.step(1e-3)
    assert run.get("force") == first
    run.set(ecc=2e-3)  # beyond the air gap: clamped, finite
    force, stiffness, eps, clamped = run.get("force", "stiffness", "eps", "clamped")
    assert math.isfinite(force) and stiffness == 0.0 and clamped == 1.0
    assert eps == pytest.approx(0.0008 / MotorGeometry().delta_ne)


def test_two_instances_keep_independent_state_and_parameters(fmu, unzipdir):
    a = FmuRunner(fmu, "a", unzipdir).init()
    b = FmuRunner(fmu, "b", unzipdir).init(remanence=0.522)  # half the remanence
    try:
        a.set(ecc=3e-4)
        b.set(ecc=3e-4)
        fa, fb = a.get("force"), b.get("force")
        # no current: the field is proportional to Br, the force to Br²
        assert fb == pytest.approx(fa / 4, rel=1e-9)
        b.set(ecc=-3e-4)
        assert a.get("force") == fa
        a.step(1e-3)
        assert b.get("force") == pytest.approx(-fb, rel=0.05)
    finally:
        a.free()
        b.free()


def test_repeated_instantiation(fmu, unzipdir):
    for i in range(50):
        FmuRunner(fmu, f"i{i}", unzipdir).init().free()


def test_integer_parameters_and_numerical_settings_apply(fmu, unzipdir):
    run = FmuRunner(fmu, "coarse", unzipdir)
    try:
        run.init(n_harmonics=4, n_angle=51 * 20, turns_per_coil=4)
        run.set(**POINT)
        geometry = MotorGeometry(turns_per_coil=4)
        expected = UefModel(geometry, n_harmonics=4, n_angle=51 * 20).evaluate(*POINT.values())
        assert run.get("force") == expected.force
    finally:
        run.free()


@pytest.mark.parametrize(
    "params, message",
    [
        ({"air_gap": 0.001}, "r_rotor must equal"),
        ({"stress_radius_ratio": 1.5}, "stress_radius_ratio"),
        ({"remanence": -1.0}, "remanence"),
    ],
)
def test_invalid_parameters_fail_with_a_clear_error(fmu, unzipdir, params, message):
    out = discarded_step_log(FmuRunner(fmu, "bad", unzipdir).init(**params), nan_output="force")
    assert "invalid parameters" in out and message in out


@pytest.mark.parametrize("name", ["force", "eps"])
def test_setting_an_output_is_refused_naming_it(fmu, unzipdir, name):
    """pythonfmu would give an output an attribute setter (the value would be overwritten at the
    next read, or not): the slave layer refuses it, as FMI asks."""
    run = FmuRunner(fmu, "set_out", unzipdir).init()
    out = discarded_step_log(run, nan_output="force", **{name: 1.0})
    assert f"output '{name}' cannot be set" in out, out
