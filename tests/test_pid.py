"""PID baseline (fmus/models/pid.py): distribution, saturation, anti-windup, damping, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.linear_car import car_metrics, simulate_car
from fmus.models.control import Measurement
from fmus.models.pid import PidController, PidParams
from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.scenario import Scenario
from fmus.models.vertical import VerticalParams


def body(vzc=0.0, zc=0.0, pr=0.0, p=0.0, rr=0.0, r=0.0) -> Measurement:
    x = np.zeros(22)
    x[16:22] = [vzc, zc, pr, p, rr, r]
    return Measurement.from_vectors(x, np.zeros(10))


def modal(f: np.ndarray) -> np.ndarray:
    """Heave force and pitch/roll moments of corner forces on the body (docs/conventions.md)."""
    vp = VerticalParams()
    return np.array([f.sum(), vp.lever_theta @ f, vp.lever_phi @ f])


def test_unsaturated_forces_realise_the_modal_pid_exactly():
    prm = PidParams(
        heave=(100.0, 0.0, 3000.0), pitch=(200.0, 0.0, 1000.0), roll=(300.0, 0.0, 2000.0), u_max=1e6
    )
    ctrl = PidController(prm)
    f = ctrl.control(body(vzc=0.1, zc=0.01, pr=-0.05, p=0.002, rr=0.03, r=-0.004))
    expected = -np.array([100 * 0.01 + 3000 * 0.1, 200 * 0.002 + 1000 * -0.05, 300 * -0.004 + 2000 * 0.03])
    np.testing.assert_allclose(modal(f), expected, rtol=1e-12)
    assert np.linalg.norm(f) <= np.linalg.norm(np.linalg.lstsq(ctrl.G, expected, rcond=None)[0]) * (1 + 1e-12)


def test_rates_are_damped():
    """The D part opposes the motion: heave, pitch and roll power of the forces is negative."""
    ctrl = PidController(
        PidParams(heave=(0.0, 0.0, 3000.0), pitch=(0.0, 0.0, 1000.0), roll=(0.0, 0.0, 2000.0))
    )
    rates = np.array([0.2, -0.1, 0.05])
    f = ctrl.control(body(vzc=rates[0], pr=rates[1], rr=rates[2]))
    assert np.all(modal(f) * rates < 0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6), st.floats(1.0, 5000.0))
def test_forces_never_exceed_u_max(state, u_max):
    ctrl = PidController(PidParams(u_max=u_max))
    for _ in range(5):
        f = ctrl.control(body(*state))
        assert np.all(np.isfinite(f)) and np.all(np.abs(f) <= u_max)


def test_back_calculation_bounds_the_integrator_and_speeds_recovery():
    def run(tracking_time):
        prm = PidParams(heave=(0.0, 2000.0, 0.0), pitch=(0.0, 0.0, 0.0), roll=(0.0, 0.0, 0.0), u_max=50.0)
        prm = PidParams(**{**prm.__dict__, "tracking_time": tracking_time})
        ctrl = PidController(prm)
        for _ in range(1000):  # 5 s of a 0.1 m heave error: the integral saturates the corners
            ctrl.control(body(zc=0.1))
        wound = ctrl.integral[0]
        steps = 0
        while ctrl.control(body(zc=-0.1))[0] < 0 and steps < 100000:  # error reversed: leave saturation
            steps += 1
        return wound, steps

    wound_aw, steps_aw = run(0.05)
    wound_free, steps_free = run(1e6)  # effectively no anti-windup
    # with back-calculation the unsaturated command stays within e·Ki·T_t of the saturation
    assert 2000.0 * wound_aw <= 4 * 50.0 + 0.1 * 2000.0 * 0.05 * 1.01
    assert wound_free == pytest.approx(0.1 * 5.0, rel=1e-3)  # without it: the whole ∫e dt
    assert steps_aw < steps_free / 3  # recovers in ~1 s instead of the 5 s it wound up


def test_non_finite_measurement_holds_the_output():
    ctrl = PidController()
    f = ctrl.control(body(vzc=0.1))
    integral = ctrl.integral.copy()
    bad = ctrl.control(body(vzc=np.nan))
    np.testing.assert_array_equal(bad, f)
    np.testing.assert_array_equal(ctrl.integral, integral)


def test_parameters_are_validated():
    with pytest.raises(TypeError):
        PidParams(gain=1.0)
    for bad in (dict(period=0.0), dict(u_max=-1.0), dict(heave=(1.0, 2.0)), dict(roll=(1.0, -1.0, 0.0))):
        with pytest.raises(ValueError):
            PidParams(**bad)


def test_closed_loop_lowers_body_acceleration_and_attitude():
    road = RoadProfile(RoadSpec(length=120.0))
    scenario = Scenario("short", "constant", 20.0, 20.0, duration=3.0)
    passive = car_metrics(simulate_car(None, road, scenario))
    pid = car_metrics(simulate_car(PidController().control, road, scenario, period=PidParams().period))
    for key in ("bva_rms", "roll_rms", "sd_rms"):
        assert pid[key] < passive[key], key
