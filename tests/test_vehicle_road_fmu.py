"""The VehicleRoad FMU: model description, equality with the model object, instances, macro step."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FmuRunner, checked_model_description, discarded_step_log, fmu_fixtures

from fmus.models.road import RoadProfile, RoadSpec, road_to_parameters
from fmus.models.scenario import PAPER_SCENARIOS, scenario_to_parameters
from fmus.models.vehicle import Vehicle, VehicleParams
from fmus.models.vertical import CORNERS

NAME = "VehicleRoad"
F_ACT = [f"f_act_{c}" for c in CORNERS]
STATE_OUTPUTS = [
    "ecc_fl",
    "ecc_rr",
    "omega_fr",
    "vx",
    "zc",
    "pitch",
    "roll",
    "zs_rl",
    "vzr_fl",
    "tire_load_fr",
]


fmu, unzipdir = fmu_fixtures(NAME, "vehicle_road")


def test_model_description_validates_with_units_and_dependencies(fmu):
    md = checked_model_description(fmu)
    variables = {v.name: v for v in md.modelVariables}
    assert float(md.defaultExperiment.stopTime) == 10.0
    assert float(md.defaultExperiment.stepSize) == pytest.approx(1e-3)
    inputs = {n for n, v in variables.items() if v.causality == "input"}
    bases = ("torque", "f_uef", "k_uef", "k1_uef", "k2_uef", "k3_uef", "ecc_uef", "f_act")
    assert inputs == {f"{b}_{c}" for b in bases for c in CORNERS}
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    for name, d in deps.items():
        assert d == (sorted(F_ACT) if name in ("az", "rcf") else []), name
    required = {"v_ref", "vx", "az", "ax", "ay", "roll", "pitch", "yaw_rate", "sideslip", "rcf"}
    required |= {"zc", "vzc", "pitch_rate", "roll_rate"}
    for base in ("ecc", "omega", "susp_defl", "tire_load", "contact", "zs", "vzs", "zr", "vzr", "zg"):
        required |= {f"{base}_{c}" for c in CORNERS}
    assert required <= set(deps)
    # the scenario and road are parameters, under the names of scenario.py and road.py
    params = {n for n, v in variables.items() if v.causality == "parameter"}
    assert set(scenario_to_parameters(PAPER_SCENARIOS["const_20"])) <= params
    assert set(road_to_parameters(RoadSpec())) <= params
    for name in (
        "m_c",
        "I_x",
        "k_s_front",
        "k_r",
        "h_pc",
        "tyre_k_y1",
        "h_max",
        "contact_stiffness",
        "drag_area",
    ):
        assert name in params, name
    assert variables["scenario_kind"].type == "Integer" and variables["road_seed"].type == "Integer"


def _model_run(n, h, torque, f_act, f_uef, k_uef, scenario="const_20"):
    veh = Vehicle(VehicleParams(), RoadProfile(RoadSpec()), PAPER_SCENARIOS[scenario])
    out = []
    for k in range(n):
        ecc_k = veh.ecc()
        veh.advance(k * h, h, torque, f_act(k), lambda t, e, ecc_k=ecc_k: f_uef + k_uef * (e - ecc_k))
        o = veh.outputs(f_act(k + 1))
        out.append(
            [o.ecc[0], o.ecc[3], o.omega[1], o.vx, o.zc, o.pitch, o.roll, o.zs[2], o.vzr[0], o.tire_load[1]]
        )
    return np.array(out)


def _start(fmu, unzipdir, name, ints=None, **reals) -> FmuRunner:
    """An initialised instance with parameters ``ints`` (Integer) and ``reals``."""
    return FmuRunner(fmu, name, unzipdir).init(**(ints or {}), **reals)


def _fmu_run(fmu, unzipdir, n, h, torque, f_act, f_uef, k_uef, name="a", ints=None, **params):
    run = _start(fmu, unzipdir, name, ints, **params)
    out = []
    try:
        run.set(**{f"torque_{c}": v for c, v in zip(CORNERS, torque, strict=True)})
        run.set(**{f"f_uef_{c}": v for c, v in zip(CORNERS, f_uef, strict=True)})
        run.set(**{f"k_uef_{c}": v for c, v in zip(CORNERS, k_uef, strict=True)})
        for k in range(n):
            run.set(**dict(zip(F_ACT, f_act(k), strict=True)))
            run.step(h)
            run.set(**dict(zip(F_ACT, f_act(k + 1), strict=True)))
            out.append(run.get(*STATE_OUTPUTS))
    finally:
        run.free()
    return np.array(out)


def test_fmu_equals_the_model_object(fmu, unzipdir):
    torque = np.array([20.0, 21.0, 19.0, 20.0])
    f_uef = np.array([30.0, -10.0, 0.0, 5.0])
    k_uef = np.array([2.0e6, 1.0e6, 0.0, 2.25e6])

    def f_act(k):
        return 100.0 * np.sin(0.05 * k + np.arange(4))

    a = _model_run(150, 1e-3, torque, f_act, f_uef, k_uef)
    b = _fmu_run(fmu, unzipdir, 150, 1e-3, torque, f_act, f_uef, k_uef)
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-15)


def test_feedthrough_is_immediate(fmu, unzipdir):
    run = FmuRunner(fmu, "ft", unzipdir).init()
    try:
        run.step(1e-3)
        az0, rcf0, vx0 = run.get("az", "rcf", "vx")
        run.set(f_act_fl=720.0)
        az1, rcf1, vx1 = run.get("az", "rcf", "vx")
        assert az1 - az0 == pytest.approx(1.0, rel=1e-9)  # 720 N on the 720 kg body
        assert rcf1 != rcf0 and vx1 == vx0
    finally:
        run.free()


def test_two_instances_are_independent(fmu, unzipdir):
    zero = np.zeros(4)
    torque = np.full(4, 20.0)

    def f_act(k):
        return zero

    alone_a = _fmu_run(fmu, unzipdir, 60, 1e-3, torque, f_act, zero, zero, "alone_a")
    seed = {"road_seed": 7}
    alone_b = _fmu_run(
        fmu, unzipdir, 60, 1e-3, torque, f_act, zero, zero, "alone_b", seed, v_start=10, v_end=10
    )
    runs = [_start(fmu, unzipdir, "a"), _start(fmu, unzipdir, "b", seed, v_start=10.0, v_end=10.0)]
    out = [[], []]
    try:
        for r in runs:
            r.set(**{f"torque_{c}": 20.0 for c in CORNERS})
        for _ in range(60):
            for r, o in zip(runs, out, strict=True):
                r.step(1e-3)
                o.append(r.get(*STATE_OUTPUTS))
    finally:
        for r in runs:
            r.free()
    np.testing.assert_array_equal(np.array(out[0]), alone_a)
    np.testing.assert_array_equal(np.array(out[1]), alone_b)
    assert not np.allclose(alone_a, alone_b)


def test_internal_step_is_independent_of_the_macro_step(fmu, unzipdir):
    zero = np.zeros(4)

    def f_act(k):
        return zero

    a = _fmu_run(fmu, unzipdir, 100, 1e-3, np.full(4, 20.0), f_act, zero, zero, "h1")
    b = _fmu_run(fmu, unzipdir, 200, 5e-4, np.full(4, 20.0), f_act, zero, zero, "h05")
    scale = np.abs(a).max(axis=0)
    assert np.all(np.abs(b[1::2] - a) <= 1e-9 * scale)  # same 0.25 ms sub-steps: rounding only


def test_scenario_from_parameters_alone(fmu, unzipdir):
    params = scenario_to_parameters(PAPER_SCENARIOS["fishhook_20"])
    run = _start(fmu, unzipdir, "fish", {"scenario_kind": params.pop("scenario_kind")}, **params)
    try:
        run.set(**{f"torque_{c}": 20.0 for c in CORNERS})
        for _ in range(2300):
            run.step(1e-3)
        steer, v_ref, yaw = run.get("steer", "v_ref", "yaw_rate")
        assert steer == pytest.approx(float(PAPER_SCENARIOS["fishhook_20"].steer(2.3)))
        assert v_ref == 20.0 and yaw > 0.05  # turning left after the first steer
    finally:
        run.free()


@pytest.mark.parametrize(
    "params, reason",
    [
        (dict(contact_stiffness=1e11), "contact is too fast for h_max"),
        (dict(uef_linearisation=2), "uef_linearisation must be 0 or 1, got 2"),
    ],
)
def test_invalid_parameter_fails_the_step_with_a_reason(fmu, unzipdir, params, reason):
    assert reason in discarded_step_log(FmuRunner(fmu, "bad", unzipdir).init(**params))


@pytest.mark.parametrize("track_width", [1.33, 1.5])
def test_coherence_model_parameter_selects_the_road_and_follows_the_track_width(fmu, unzipdir, track_width):
    # road_coherence_model 2 = isotropic; road_track_spacing -1 (its default) = (T_f + T_r)/2.
    ints = {"road_coherence_model": 2}
    run = _start(fmu, unzipdir, "iso", ints, T_f=track_width, T_r=track_width)
    try:
        run.set(**{f"torque_{c}": 20.0 for c in CORNERS})
        for _ in range(500):
            run.step(1e-3)
        s, zg_fl, zg_fr = run.get("distance", "zg_fl", "zg_fr")
    finally:
        run.free()
    road = RoadProfile(RoadSpec(coherence_model="isotropic", track_spacing=track_width))
    assert (zg_fl, zg_fr) == (
        pytest.approx(float(road.height(0, s)), rel=1e-12),
        pytest.approx(float(road.height(1, s)), rel=1e-12),
    )
    independent = RoadProfile(RoadSpec(coherence_model="independent", track_spacing=track_width))
    assert zg_fr != pytest.approx(float(independent.height(1, s)), rel=1e-3)
