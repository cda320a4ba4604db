"""DmpcController and PidController FMUs: valid descriptions, same connectors, the FMU equals the
model object, no NaN out, forced QP failures give the safe action and are counted."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FmuRunner, built_fmu
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from benchmarks.linear_car import simulate_car
from fmus.models.control import CORNERS, Measurement, SampledController, input_names
from fmus.models.dmpc import DmpcParams, vehicle_controller
from fmus.models.pid import PidController
from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.scenario import Scenario

NAMES = ("DmpcController", "PidController")
FORCES = tuple(f"f_act_{c}" for c in CORNERS)
H = 1e-3  # master step


def signals(x: np.ndarray, zg: np.ndarray, k_uef: float = 2.25e6) -> dict[str, float]:
    """Connector values of the linear model's state ``x`` (22,) on road heights ``zg``."""
    out = dict(
        zc=x[17], vzc=x[16], pitch=x[19], pitch_rate=x[18], roll=x[21], roll_rate=x[20], ax=0.0, ay=0.0
    )
    for i, c in enumerate(CORNERS):
        vzs, zs, vzr, zr = x[4 * i : 4 * i + 4]
        out |= {f"vzs_{c}": vzs, f"zs_{c}": zs, f"vzr_{c}": vzr, f"zr_{c}": zr}
        out |= {f"zg_{c}": zg[i], f"f_uef_{c}": k_uef * (zs - zr)}
    return {k: float(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def trajectory() -> list[dict[str, float]]:
    """0.15 s of passive driving at 20 m/s (after 1 s), sampled at the master step."""
    road = RoadProfile(RoadSpec(length=100.0))
    run = simulate_car(None, road, Scenario("t", "constant", 20.0, 20.0, duration=1.15))
    k0 = int(round(1.0 / H))
    zg = np.asarray(run.x[:-1, [3, 7, 11, 15]] - run.y[:, [2, 5, 8, 11]])
    return [signals(run.x[k], zg[k]) for k in range(k0, len(run.t))]


def init(run: FmuRunner, reals=None, integers=None) -> FmuRunner:
    return run.init(**(reals or {}), **(integers or {}))


def drive(run: FmuRunner, inputs: list[dict[str, float]]) -> np.ndarray:
    out = []
    for values in inputs:
        run.set(**values)
        run.step(H)
        out.append(run.get(*FORCES))
    return np.array(out)


def drive_model(law, period: float, inputs: list[dict[str, float]]) -> np.ndarray:
    sampler = SampledController(law, period)
    out = []
    for k, values in enumerate(inputs):
        sampler.advance(k * H, H, Measurement.from_signals(values))
        out.append(sampler.output.copy())
    return np.array(out)


@pytest.mark.parametrize("name", NAMES)
def test_fmu_validates_with_the_controller_connectors(name):
    path = built_fmu(name)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == input_names()
    outputs = {u.variable.name: u for u in md.outputs}
    for f in FORCES:
        assert outputs[f].dependencies == []  # computed in doStep and held: no feedthrough
        assert outputs[f].variable.unit == "N"


def test_both_controllers_have_the_same_connectors():
    def connectors(name):
        md = read_model_description(str(built_fmu(name)))
        return [
            (v.name, v.causality, v.unit)
            for v in md.modelVariables
            if v.name in set(input_names()) | set(FORCES)
        ]

    assert connectors("DmpcController") == connectors("PidController")


def test_dmpc_fmu_equals_the_model_object(trajectory):
    run = init(FmuRunner(built_fmu("DmpcController"), "dmpc"))
    try:
        got = drive(run, trajectory)
        failures = run.fmu.getInteger([run.vr["qp_failures"]])[0]
    finally:
        run.free()
    ctrl = vehicle_controller(DmpcParams())
    expected = drive_model(ctrl, ctrl.params.period, trajectory)
    assert np.array_equal(got, expected)
    assert np.max(np.abs(got)) > 10.0  # the controller acts
    assert failures == ctrl.qp_failures == 0


def test_pid_fmu_equals_the_model_object(trajectory):
    run = init(FmuRunner(built_fmu("PidController"), "pid"))
    try:
        got = drive(run, trajectory)
    finally:
        run.free()
    law = PidController()
    assert np.array_equal(got, drive_model(law, law.params.period, trajectory))
    assert np.max(np.abs(got)) > 1.0


@pytest.mark.parametrize("name", NAMES)
def test_no_nan_comes_out_for_extreme_inputs(name):
    rng = np.random.default_rng(5)
    run = init(FmuRunner(built_fmu(name), "extreme"))
    try:
        for k in range(40):
            scale = 10.0 ** rng.uniform(-6, 3)
            run.set(
                **{n: float(v) for n, v in zip(input_names(), rng.standard_normal(32) * scale, strict=True)}
            )
            run.step(H)
            forces = np.array(run.get(*FORCES))
            assert np.all(np.isfinite(forces)), k
            assert np.all(np.abs(forces) <= 2000.0)
    finally:
        run.free()


def test_forced_qp_failure_gives_the_safe_action_and_counts(trajectory):
    # OSQP stopped after one iteration: DAQP (the default) solves exactly, with no limit to force
    integers = {"qp_solver": 0, "qp_max_iter": 1}
    run = init(FmuRunner(built_fmu("DmpcController"), "failing"), integers=integers)
    try:
        got = drive(run, trajectory[:20])
        failures = run.fmu.getInteger([run.vr["qp_failures"]])[0]
        cost = run.get("cost")
    finally:
        run.free()
    samples = 4  # 20 steps of 1 ms at a 5 ms period
    assert failures >= 4 * samples  # every corner QP of every sample failed
    assert np.array_equal(got, np.zeros_like(got))  # no previous plan: the safe action is zero
    assert math.isfinite(cost)
