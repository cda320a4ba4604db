"""In-wheel motor drive model (fmus/models/drive.py): plant, deadbeat current loop, speed loop.

Independent checks: the dq plant against a numerical ODE solution, the torque against the
abc back-EMF power, the power balance, and closed-loop runs against a point-mass vehicle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fmus.models import motor, uef
from fmus.models.drive import (
    DpccDriveModel,
    DriveParams,
    deadbeat_voltage,
    discretise,
    inverse_park,
    limit_voltage,
    park,
    q_current_range,
    steady_voltage,
)

P = DriveParams()
R_WHEEL = 0.3  # m

# Point-mass longitudinal vehicle moved by one drive (a quarter of the car, four driven wheels):
# Table A3 masses, 720 + 4*(17 + 22.5) = 878 kg; rolling resistance coefficient 0.015 (smoothed
# through zero speed); aerodynamic drag 0.5*rho*Cd*A*v^2 with rho = 1.2 kg/m3, Cd*A = 0.3*2.0 m2;
# no tyre slip (omega = vx/r).
M_QUARTER = 878.0 / 4
F_ROLL = 0.015 * M_QUARTER * 9.81
C_DRAG = 0.5 * 1.2 * 0.6 / 4


def resistance(v: float) -> float:
    """N, road-load force on the quarter car at speed v (m/s)."""
    return F_ROLL * math.tanh(v / 0.05) + C_DRAG * v * abs(v)


def ramp(v0: float, v1: float, accel: float, t0: float = 0.0):
    """Reference speed: v0 until t0, then a ramp at |accel| (m/s2) to v1."""

    def v_ref(t: float) -> float:
        dv = accel * max(t - t0, 0.0)
        return min(v0 + dv, v1) if v1 >= v0 else max(v0 - dv, v1)

    return v_ref


def closed_loop(v_ref, duration, v0=0.0, h=1e-3, params=P, preset=True):
    """Drive + point mass at macro step h (torque held over the step). Returns arrays per step."""
    torque0 = resistance(v0) * R_WHEEL if preset else 0.0
    drive = DpccDriveModel(params, torque=torque0)
    v = v0
    rows = []
    for k in range(int(round(duration / h))):
        t = k * h
        drive.advance(t, h, v_ref(t), v, v / R_WHEEL)
        out = drive.outputs
        for _ in range(4):
            v += (out.torque / R_WHEEL - resistance(v)) / M_QUARTER * (h / 4)
        rows.append((t + h, v_ref(t + h), v, out.i_d, out.i_q, out.u_d, out.u_q, out.torque))
    names = ("t", "v_ref", "v", "i_d", "i_q", "u_d", "u_q", "T")
    return {k: np.array(c) for k, c in zip(names, zip(*rows, strict=True), strict=True)}


# -- transforms and plant -------------------------------------------------------------------------


@given(
    st.floats(-100, 100),
    st.floats(-100, 100),
    st.floats(-20.0, 20.0),
)
def test_inverse_park_is_balanced_with_amplitude_of_the_dq_vector(i_d, i_q, theta):
    ia, ib, ic = inverse_park(i_d, i_q, theta)
    mag = math.hypot(i_d, i_q)
    assert abs(ia + ib + ic) <= 1e-9 * (1 + mag)
    # balanced set of amplitude |i_dq|: sum of squares = 1.5*amplitude^2
    assert ia * ia + ib * ib + ic * ic == pytest.approx(1.5 * mag * mag, rel=1e-9, abs=1e-9)
    d, q = park(ia, ib, ic, theta)
    assert (d, q) == (pytest.approx(i_d, abs=1e-9), pytest.approx(i_q, abs=1e-9))


def test_park_matches_the_conventions_page():
    # conventions.md: i_a = I cos(th), i_b = I cos(th - 2pi/3), i_c = I cos(th + 2pi/3) is pure d
    theta = np.linspace(0, 4 * np.pi, 17)
    i_d, i_q = park(np.cos(theta), np.cos(theta - 2 * np.pi / 3), np.cos(theta + 2 * np.pi / 3), theta)
    np.testing.assert_allclose(i_d, 1.0, atol=1e-12)
    np.testing.assert_allclose(i_q, 0.0, atol=1e-12)


@settings(max_examples=20, deadline=None)
@given(
    st.floats(0.05, 1.0),
    st.floats(1e-5, 1e-3),
    st.floats(-3000.0, 3000.0),
    st.floats(-100.0, 100.0),
    st.floats(-100.0, 100.0),
    st.floats(1e-5, 1e-3),
)
def test_exact_discretisation_matches_the_dq_ode(r, l, omega_e, u_d, u_q, dt):
    psi, i0 = 0.0635, complex(3.0, -7.0)

    def rhs(_t, x):  # the dq voltage equations, real form
        i_d, i_q = x
        return [
            (u_d - r * i_d + omega_e * l * i_q) / l,
            (u_q - r * i_q - omega_e * l * i_d - omega_e * psi) / l,
        ]

    sol = solve_ivp(rhs, (0.0, dt), [i0.real, i0.imag], method="DOP853", rtol=1e-11, atol=1e-11)
    a, b = discretise(r, l, omega_e, dt)
    i1 = a * i0 + b * (complex(u_d, u_q) - 1j * omega_e * psi)
    scale = 1.0 + abs(i0) + abs(complex(u_d, u_q)) / r
    assert abs(i1 - complex(*sol.y[:, -1])) <= 1e-8 * scale


# -- deadbeat current loop --------------------------------------------------------------------


def current_step(params, omega, iq0, iq1, n_before=30, n_after=60):
    """i_q after each control period following a q-reference step (current mode, omega held)."""
    drive = DpccDriveModel(params, torque=iq0 * params.kt)
    ts = params.ts
    for k in range(n_before):
        drive.advance(k * ts, ts, 0.0, 0.0, omega, iq_ref=iq0)
    out, sat = [], []
    for k in range(n_before, n_before + n_after):
        drive.advance(k * ts, ts, 0.0, 0.0, omega, iq_ref=iq1)
        out.append(drive.i)
        sat.append(drive.saturated)
    return np.array(out), any(sat)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 70.0), st.floats(-60.0, 60.0), st.floats(-60.0, 60.0))
def test_deadbeat_reaches_a_q_step_in_two_periods_without_overshoot(omega, iq0, iq1):
    lo, hi = q_current_range(P.pole_pairs * omega, P.r_s, P.l_s, P.psi_f, P.u_margin * P.u_max, P.i_max)
    assume(lo <= min(iq0, iq1) and max(iq0, iq1) <= hi and abs(iq1 - iq0) > 1.0)
    i, saturated = current_step(P, omega, iq0, iq1)
    assume(not saturated)  # a step inside the voltage limit
    step = iq1 - iq0
    assert abs(i[0].imag - iq0) < 1e-9 * (1 + abs(iq0))  # the computation delay: one period unchanged
    assert abs(i[1].imag - iq1) <= 0.01 * abs(step)  # at the reference after two periods
    overshoot = np.max((i.imag - iq1) * np.sign(step))
    assert overshoot <= 0.02 * abs(step)
    assert np.max(np.abs(i.real)) < 1e-6  # i_d stays at 0


@pytest.mark.parametrize(
    "lf, rf", [(1.3, 1.0), (0.7, 1.0), (1.0, 1.3), (1.0, 0.7), (1.3, 1.3), (0.7, 0.7), (1.3, 0.7), (0.7, 1.3)]
)
def test_deadbeat_stays_stable_with_30_percent_L_or_R_error(lf, rf):
    omega, iq1 = 50.0, 30.0  # 15 m/s
    for gain in (P.dob_gain, 0.0):
        params = DriveParams(l_ctrl_factor=lf, r_ctrl_factor=rf, dob_gain=gain, psi_f=P.psi_f)
        i, _ = current_step(params, omega, 0.0, iq1, n_after=300)
        tail = i[-50:]
        assert np.ptp(tail.real) < 1e-6 and np.ptp(tail.imag) < 1e-6  # settled: stable
        error = abs(tail[-1] - 1j * iq1) / iq1
        if gain > 0:  # the disturbance observer removes the steady-state error
            assert error < 1e-3
        else:  # plain deadbeat: bounded error, of the order of the R error (R*Ts/L ~ 1)
            assert error < 0.35


def test_paper_euler_predictor_is_not_deadbeat_at_this_rl_time_constant():
    # R*Ts/L = 1.03: the forward-Euler prediction of eq. 16 misses the step by far after 2 periods
    euler = DriveParams(predictor="euler", dob_gain=0.0, psi_f=P.psi_f)
    i, _ = current_step(euler, 30.0, 0.0, 20.0)
    assert abs(i[1].imag - 20.0) > 0.1 * 20.0
    assert abs(i[-1].imag - 20.0) < 0.01 * 20.0  # but it converges


def test_deadbeat_formula_targets_the_current_two_periods_ahead():
    a, b = discretise(P.r_s, P.l_s, 1000.0, P.ts)
    emf = 1j * 1000.0 * P.psi_f
    i0, u0, ref = complex(1.0, 5.0), complex(-2.0, 70.0), complex(0.0, 12.0)
    u, i1 = deadbeat_voltage(ref, i0, u0, emf, a, b)
    assert i1 == pytest.approx(a * i0 + b * (u0 - emf))
    assert a * i1 + b * (u - emf) == pytest.approx(ref)


def test_voltage_limit_is_a_radial_projection_onto_the_inscribed_circle():
    u_max = P.v_dc / math.sqrt(3)
    assert P.u_max == pytest.approx(u_max)
    u, sat = limit_voltage(complex(300.0, 400.0), u_max)
    assert (
        sat
        and abs(u) == pytest.approx(u_max)
        and math.atan2(u.imag, u.real) == pytest.approx(math.atan2(400, 300))
    )
    assert limit_voltage(complex(1.0, 2.0), u_max) == (complex(1.0, 2.0), False)


def test_q_current_range_holds_exactly_the_steady_voltages_inside_the_limit():
    omega_e, u_lim = P.pole_pairs * 70.0, 130.0
    lo, hi = q_current_range(omega_e, P.r_s, P.l_s, P.psi_f, u_lim, 1e9)
    for iq, inside in ((lo, None), (hi, None), (0.5 * (lo + hi), True), (hi + 1, False), (lo - 1, False)):
        mag = abs(steady_voltage(1j * iq, P.r_s, P.l_s, omega_e, P.psi_f))
        if inside is None:
            assert mag == pytest.approx(u_lim, rel=1e-9)
        else:
            assert (mag < u_lim) == inside


def test_table_a2_72_volt_bus_cannot_hold_20_m_per_s_but_the_default_bus_can():
    omega_e = P.pole_pairs * 20.0 / R_WHEEL
    needed = abs(steady_voltage(1j * 40.0, P.r_s, P.l_s, omega_e, P.psi_f))  # ~1 m/s2 at 20 m/s
    assert needed > 72.0 / math.sqrt(3)  # no torque at all is possible at id = 0 ...
    lo72, hi72 = q_current_range(omega_e, P.r_s, P.l_s, P.psi_f, 72.0 / math.sqrt(3), P.i_max)
    assert lo72 == hi72  # ... the back-EMF alone exceeds the 72 V limit
    lo, hi = q_current_range(omega_e, P.r_s, P.l_s, P.psi_f, P.u_margin * P.u_max, P.i_max)
    assert hi > 40.0 and lo < -40.0


# -- torque, phases, power --------------------------------------------------------------------


@pytest.mark.parametrize("omega, iq", [(66.7, 40.0), (20.0, -25.0), (5.0, 10.0)])
def test_torque_equals_abc_back_emf_power_and_phases_are_balanced(omega, iq):
    drive = DpccDriveModel(P, torque=iq * P.kt, theta_e=0.3)
    h = 1e-3
    for k in range(50):
        drive.advance(k * h, h, 0.0, 0.0, omega, iq_ref=iq)
        out = drive.outputs
        th = out.theta_e
        # PM flux of phase x is psi_f*cos(theta_e - shift_x); e_x = d(psi_x)/dt
        emf = [
            -P.pole_pairs * omega * P.psi_f * math.sin(th - s) for s in (0, 2 * math.pi / 3, -2 * math.pi / 3)
        ]
        power = emf[0] * out.i_a + emf[1] * out.i_b + emf[2] * out.i_c
        assert out.torque == pytest.approx(power / omega, rel=0.01)
        assert out.torque == pytest.approx(1.5 * P.pole_pairs * P.psi_f * out.i_q, rel=0.01)
        assert abs(out.i_a + out.i_b + out.i_c) < 1e-9 * abs(iq)
        assert math.sqrt((out.i_a**2 + out.i_b**2 + out.i_c**2) / 1.5) == pytest.approx(
            math.hypot(out.i_d, out.i_q)
        )
        assert abs(out.i_d) < 1e-6


def test_phase_sequence_makes_the_armature_field_rotate_with_the_rotor():
    # motor.py's working-harmonic armature-field angle for the drive's phase currents, advancing
    # with theta_e: a positive sequence turns the field in the rotor's direction, p times slower
    drive = DpccDriveModel(P, torque=30.0 * P.kt)
    omega, h = 10.0, 2e-4
    angles, thetas = [], []
    for k in range(40):
        drive.advance(k * h, h, 0.0, 0.0, omega, iq_ref=30.0)
        out = drive.outputs
        angles.append(motor.armature_field_angle(out.i_a, out.i_b, out.i_c))
        thetas.append(out.theta_e)
    field = np.unwrap(np.array(angles) * P.pole_pairs) / P.pole_pairs  # mechanical rad
    rotor = np.unwrap(np.array(thetas)) / P.pole_pairs
    np.testing.assert_allclose(np.diff(field), np.diff(rotor), rtol=1e-6, atol=1e-9)
    assert np.all(np.diff(field) > 0)
    # and a q-current field leads the rotor d-axis by 90 degrees electrical
    lead = np.angle(np.exp(1j * P.pole_pairs * (field - rotor)))
    np.testing.assert_allclose(lead, math.pi / 2, atol=1e-9)


@pytest.mark.parametrize("v, accel_torque", [(20.0, 0.0), (10.0, 0.0), (15.0, -60.0)])
def test_power_balance_and_a_start_without_transient(v, accel_torque):
    omega = v / R_WHEEL
    torque = resistance(v) * R_WHEEL + accel_torque
    drive = DpccDriveModel(P, torque=torque)
    h = 1e-3
    for k in range(200):  # vx = v_ref: zero speed error, so the preset must hold exactly
        drive.advance(k * h, h, v, v, omega)
        assert drive.torque == pytest.approx(torque, rel=1e-9, abs=1e-9)
    out = drive.outputs
    p_elec = 1.5 * (out.u_d * out.i_d + out.u_q * out.i_q)
    p_mech = out.torque * omega
    p_cu = 1.5 * P.r_s * (out.i_d**2 + out.i_q**2)
    assert p_elec == pytest.approx(p_mech + p_cu, rel=0.01)
    assert drive.electrical_power == pytest.approx(p_elec)
    if accel_torque < 0:  # regenerative: power flows back to the DC bus
        assert p_elec < 0


# -- speed loop against a point-mass vehicle ----------------------------------------------------


SCENARIOS = {
    "0-5 m/s at 1 m/s2": (ramp(0.0, 5.0, 1.0), 6.0, 0.0),
    "20 m/s cruise": (lambda t: 20.0, 3.0, 20.0),
    "15-20 m/s at 1 m/s2": (ramp(15.0, 20.0, 1.0, 0.5), 6.5, 15.0),
    "20-15 m/s braking at 1 m/s2": (ramp(20.0, 15.0, 1.0, 0.5), 6.5, 20.0),
    "0-20 m/s at 1 m/s2 (paper)": (ramp(0.0, 20.0, 1.0), 21.0, 0.0),
    "20-0 m/s braking at 1 m/s2 (paper)": (ramp(20.0, 0.0, 1.0, 0.5), 21.0, 20.0),
}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_speed_tracking_within_limits(name):
    v_ref, duration, v0 = SCENARIOS[name]
    r = closed_loop(v_ref, duration, v0)
    settled = (r["t"] >= 1.0) & (r["v_ref"] >= 1.0)
    error = np.abs(r["v"] - r["v_ref"])[settled] / r["v_ref"][settled]
    assert error.max() < 0.02, f"{name}: speed error {error.max():.3%}"
    assert np.max(np.hypot(r["u_d"], r["u_q"])) <= P.u_max * (1 + 1e-12)
    assert np.max(np.hypot(r["i_d"], r["i_q"])) <= P.i_max * (1 + 1e-9)
    if "braking" in name:  # electric (regenerative) braking: negative torque while decelerating
        braking = (r["v_ref"] < v0 - 1.0) & (r["v_ref"] > r["v_ref"][-1] + 1.0)
        assert np.all(r["T"][braking] < 0)


def test_saturated_speed_loop_does_not_wind_up():
    drive = DpccDriveModel(P)
    h = 1e-3
    t = 0.0
    for _ in range(2000):  # 2 s at the current limit (v_ref far above vx)
        drive.advance(t, h, 10.0, 1.0, 1.0 / R_WHEEL)
        t += h
    assert drive.i_q_ref == pytest.approx(P.i_max)
    for _ in range(20):  # now vx passes v_ref: the demand must leave the limit at once
        drive.advance(t, h, 10.0, 10.05, 10.05 / R_WHEEL)
        t += h
    assert drive.i_q_ref < 0.5 * P.i_max


def test_voltage_limited_at_high_speed_without_windup():
    drive = DpccDriveModel(P)
    v = 26.0  # back-EMF ~ 129 V of the 137 V reference cap
    h = 1e-3
    t = 0.0
    for _ in range(1000):
        drive.advance(t, h, v + 5.0, v, v / R_WHEEL)
        t += h
        assert math.hypot(drive.u_applied.real, drive.u_applied.imag) <= P.u_max * (1 + 1e-12)
    lo, hi = q_current_range(P.pole_pairs * v / R_WHEEL, P.r_s, P.l_s, P.psi_f, P.u_margin * P.u_max, P.i_max)
    assert hi < P.i_max  # voltage, not current, limits here
    assert drive.i.imag == pytest.approx(hi, rel=1e-6)
    for _ in range(20):
        drive.advance(t, h, v, v + 0.05, (v + 0.05) / R_WHEEL)
        t += h
    assert drive.i_q_ref < 0.5 * hi


# -- independence of the macro step ---------------------------------------------------------------


def _prescribed(h, duration=5.6):
    """Drive outputs at the communication points for smooth prescribed inputs (0-5 m/s ramp)."""

    def vx(t):
        return ramp(0.0, 5.0, 1.0, 0.1)(t) + 0.005 * math.sin(2 * math.pi * 2 * t)

    drive = DpccDriveModel(P)
    out = {}
    for k in range(int(round(duration / h))):
        t = k * h
        drive.advance(t, h, ramp(0.0, 5.0, 1.0, 0.1)(t), vx(t), vx(t) / R_WHEEL)
        o = drive.outputs
        out[round((t + h) * 1e5)] = (o.i_d, o.i_q, o.i_a, o.i_b, o.i_c)
    return out


def test_currents_agree_between_1_ms_and_0_1_ms_macro_steps():
    coarse, fine = _prescribed(1e-3), _prescribed(1e-4)
    keys = sorted(set(coarse) & set(fine))
    assert len(keys) == 5600
    a = np.array([coarse[k] for k in keys])
    b = np.array([fine[k] for k in keys])
    peak = np.max(np.hypot(b[:, 0], b[:, 1]))
    assert peak > 20.0
    assert np.max(np.abs(a - b)) < 0.01 * peak


def test_internal_stepping_is_exact_for_any_macro_step():
    # inputs that change only every 3.7 ms: macro steps of 3.7 ms, 0.37 ms (not multiples of Ts)
    # and 0.037 ms (shorter than Ts) must give the same dq state at the common points
    def inputs(t):
        j = math.floor(t / 3.7e-3 + 1e-9)
        return 5.0 + 0.02 * math.sin(j), 5.0 + 0.02 * math.cos(1.3 * j)

    results = []
    for h, n in ((3.7e-3, 1), (3.7e-4, 10), (3.7e-5, 100)):
        drive = DpccDriveModel(P)
        t, rows = 0.0, []
        for j in range(60):
            for m in range(n):
                v_ref, vx = inputs(j * 3.7e-3)
                drive.advance(t, h, v_ref, vx, 5.0 / R_WHEEL)
                t = (j * n + m + 1) * h
            rows.append((drive.i, drive.u_applied, drive.i_q_ref))
        results.append(np.array(rows))
    scale = np.max(np.abs(results[0]))
    for other in results[1:]:
        assert np.max(np.abs(other - results[0])) < 1e-9 * scale


# -- parameters and API ---------------------------------------------------------------------------


def test_flux_linkage_comes_from_the_motor_model():
    assert P.psi_f == uef.flux_linkage()
    assert P.pole_pairs == motor.MotorGeometry().pole_pairs == 23
    assert P.kt == pytest.approx(1.5 * 23 * P.psi_f)
    assert 0.05 < P.psi_f < 0.08  # docs/design.md §11: about 0.0635 Wb from Table A1


def test_bad_parameters_and_calls_raise():
    with pytest.raises(TypeError):
        DriveParams(inductance=1e-3)
    for bad in (dict(r_s=0.0), dict(ts=-1e-4), dict(pole_pairs=2.5), dict(dob_gain=1.5), dict(u_margin=1.2)):
        with pytest.raises(ValueError):
            DriveParams(psi_f=0.06, **bad)
    with pytest.raises(ValueError):
        DriveParams(predictor="rk4", psi_f=0.06)
    drive = DpccDriveModel(P)
    drive.advance(0.0, 1e-3, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="drive is at"):
        drive.advance(0.5, 1e-3, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        drive.advance(1e-3, -1e-3, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        drive.advance(1e-3, 1e-3, math.nan, 0.0, 0.0)
    with pytest.raises(ValueError):
        DpccDriveModel(P, torque=1e4)  # beyond the current limit


def test_steady_start_holds_a_cruise_on_the_vehicle_road_load():
    """Started in steady state, the road-load feed-forward holds 20 m/s on the vehicle's own
    rolling resistance and drag (computed here from the vehicle model's defaults): no transient."""
    from fmus.models.vehicle import VehicleParams

    vp = VehicleParams()
    mass = vp.vertical.m_total / 4

    def road_load(v):  # per wheel: rolling resistance + aerodynamic drag, N
        rolling = vp.tyre.rolling_resistance * mass * vp.vertical.g
        return rolling + 0.125 * vp.air_density * vp.drag_area * v * v

    drive = DpccDriveModel(P)  # torque=None: steady start
    v, h = 20.0, 1e-3
    worst = 0.0
    for k in range(3000):
        drive.advance(k * h, h, 20.0, v, v / R_WHEEL)
        v += (drive.torque / R_WHEEL - road_load(v)) / mass * h
        worst = max(worst, abs(v - 20.0))
    assert worst < 1e-3
    assert drive.torque == pytest.approx(road_load(20.0) * R_WHEEL, rel=1e-3)
