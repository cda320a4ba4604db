"""The 18-DOF vehicle: equilibrium, modes, ride, cornering, UEF coupling, contact, energy."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmus.models.road import RoadProfile, RoadSpec, iso8608_psd, track_coherence
from fmus.models.scenario import Scenario
from fmus.models.tyre import MagicFormula, cornering_stiffness
from fmus.models.vehicle import _N, STATE_NAMES, Vehicle, VehicleParams, no_uef, rcf
from fmus.models.vertical import (
    CORNERS,
    STATES,
    corner_heights,
    generalised_forces,
    linear_model,
    static_loads,
)

P = VehicleParams()
VP = P.vertical
Z4 = np.zeros(4)
M_EFF = VP.m_s[0] * VP.m_r[0] / (VP.m_s[0] + VP.m_r[0])
POS = [STATES.index(n) for n in STATES if not n.startswith("v") and not n.endswith("_rate")]
IDX = {n: i for i, n in enumerate(STATE_NAMES)}


def flat() -> RoadProfile:
    return RoadProfile(RoadSpec(gd_n0=0.0))


def constant(v: float, duration: float = 100.0) -> Scenario:
    return Scenario("test", "constant", v, v, duration=duration)


def hold_speed(veh: Vehicle, o) -> np.ndarray:
    """A test driver: feed-forward of drag and rolling resistance plus a P term (N m per wheel)."""
    p = veh.params
    resist = (
        0.5 * p.air_density * p.drag_area * o.vx * abs(o.vx) + p.tyre.rolling_resistance * VP.m_total * VP.g
    )
    return np.full(4, resist * p.wheel_radius / 4 + 100.0 * (o.v_ref - o.vx))


def crossing_frequency(t, y) -> float:
    """Frequency (Hz) from the interpolated zero crossings of y(t) (exact for a damped sinusoid)."""
    t, y = np.asarray(t), np.asarray(y)
    i = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    assert len(tc) >= 3, "too few zero crossings to measure a frequency"
    return (len(tc) - 1) / (2.0 * (tc[-1] - tc[0]))


def jacobian(veh: Vehicle, uef=no_uef) -> np.ndarray:
    x0 = veh.state
    f0 = veh.derivatives(veh.t, x0, Z4, Z4, uef)
    J = np.empty((_N, _N))
    for j in range(_N):
        x = x0.copy()
        x[j] += 1e-7
        J[:, j] = (veh.derivatives(veh.t, x, Z4, Z4, uef) - f0) / 1e-7
    return J


def free_decay(veh: Vehicle, lam: complex, vec: np.ndarray, amplitude: float, uef=no_uef):
    """Start the vehicle in the (real part of the) mode, measure its frequency from zero crossings
    of the dominant vertical coordinate. Returns (measured Hz, coordinate name)."""
    vpos = [IDX[STATES[i]] for i in POS]
    k = vpos[int(np.argmax(np.abs(vec[vpos])))]
    veh.set_state(veh.state + np.real(vec) * amplitude / abs(vec[k]))
    f = lam.imag / (2 * np.pi)
    h = min(1e-3, 1.0 / (40 * f))
    n = int(2.6 / (f * h))  # 2.6 periods: 5 crossings
    ts, ys = [], []
    for _ in range(n):
        ts.append(veh.t)
        ys.append(veh.x[k])
        veh.advance(veh.t, h, Z4, Z4, uef)
    return crossing_frequency(ts, ys), STATE_NAMES[k]


@pytest.mark.slow
def test_equilibrium_at_rest_for_10_s():
    veh = Vehicle(P, RoadProfile(RoadSpec(road_class="B")), constant(0.0))
    assert np.all(veh.derivatives(0.0, veh.state, Z4, Z4, no_uef) == 0.0)
    for k in range(1000):
        veh.advance(k * 1e-2, 1e-2, Z4, Z4)
    assert veh.t == pytest.approx(10.0)
    assert np.max(np.abs(veh.x)) < 1e-9


@pytest.mark.slow
def test_free_decay_matches_linearised_eigenfrequencies():
    """Body, wheel-hop and stator-rotor modes of the vehicle against the shared linear vertical
    model (within 2 %) and the vehicle's own linearisation (within 0.3 %)."""
    veh0 = Vehicle(P, flat(), constant(0.0))
    ev_v = np.linalg.eigvals(linear_model(VP).A)
    ev_v = np.sort_complex(ev_v[ev_v.imag > 0])
    ev_v = ev_v[np.argsort(ev_v.imag)]
    ev_j, vec_j = np.linalg.eig(jacobian(veh0))
    seen = {}
    for idx in (0, 1, 2, 3, 6, 7):  # pitch, roll, bounce, rear and front hop, stator-rotor
        lam_v = ev_v[idx]
        j = int(np.argmin(np.abs(ev_j - lam_v)))
        veh = Vehicle(P, flat(), constant(0.0))
        amp = 1e-3 if lam_v.imag < 2 * np.pi * 50 else 3e-5
        f_meas, coord = free_decay(veh, ev_j[j], vec_j[:, j], amp)
        f_lin = lam_v.imag / (2 * np.pi)
        assert f_meas == pytest.approx(f_lin, rel=0.02), coord
        assert f_meas == pytest.approx(ev_j[j].imag / (2 * np.pi), rel=3e-3), coord
        seen[coord] = f_meas
        assert np.all(veh.outputs().contact == 0)
    f = sorted(seen.values())
    assert all(0.9 < x < 1.5 for x in f[:3]), seen  # body
    assert all(11.0 < x < 12.0 for x in f[3:5]), seen  # wheel hop
    assert 100.0 < f[5] < 106.0, seen  # stator-rotor
    assert {"pitch", "roll", "zc"} <= set(seen)


@pytest.mark.slow
def test_passive_ride_at_20_m_s_class_b_road():
    """10 s at 20 m/s on class B, no UEF, no active force: docs/design.md §12's reference magnitudes."""
    veh = Vehicle(P, RoadProfile(RoadSpec(road_class="B", seed=1)), constant(20.0, 10.0))
    rec = []
    for k in range(10000):
        o = veh.outputs()
        rec.append((o.t, o.az, o.susp_defl[0], o.tire_load[0], o.ecc[0], o.vx, o.contact.max()))
        veh.advance(k * 1e-3, 1e-3, hold_speed(veh, o), Z4)
    r = np.array(rec)
    w = r[:, 0] >= 1.0  # the scenario's analysis window (both axles past the lead-in)
    bva, sd, tdl, re = (np.sqrt(np.mean(r[w, i] ** 2)) for i in (1, 2, 3, 4))
    print(
        f"passive 20 m/s fl: bva {bva:.3f} m/s2, sd {sd * 100:.3f} cm, tdl {tdl:.1f} N, re {re * 1e3:.4f} mm"
    )
    assert 0.45 <= bva <= 0.75
    assert 0.62e-2 / 1.5 <= sd <= 0.62e-2 * 1.5  # docs/design.md §12: 0.62 cm
    assert 436 / 1.5 <= tdl <= 436 * 1.5  # docs/design.md §12: 436 N
    assert 0.072e-3 / 1.5 <= re <= 0.072e-3 * 1.5  # docs/design.md §12: 0.072 mm without UEF
    assert np.all(np.abs(r[w, 5] - 20.0) < 0.05) and r[:, 6].max() == 0


def full_car_matrices(p) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M, C, K and the road input matrix B of the 11-DOF vertical car, written out by hand from
    the load path of docs/model.md (body heave, pitch, roll; stator and rotor per corner):
    M q'' + C q' + K q = B z_g, q = (z_c, theta, phi, z_s[4], z_r[4])."""
    l_theta = np.array([-p.a, -p.a, p.b, p.b])
    l_phi = np.array([p.T_f, -p.T_f, p.T_r, -p.T_r]) / 2
    m, c, k = np.zeros((11, 11)), np.zeros((11, 11)), np.zeros((11, 11))
    b = np.zeros((11, 4))
    m[0, 0], m[1, 1], m[2, 2] = p.m_c, p.I_y, p.I_x
    for i in range(4):
        s, r = 3 + i, 7 + i
        m[s, s], m[r, r] = p.m_s[i], p.m_r[i]
        spring = np.zeros(11)  # z_s - z_b, z_b = z_c + l_theta theta + l_phi phi
        spring[[s, 0, 1, 2]] = 1.0, -1.0, -l_theta[i], -l_phi[i]
        k += p.k_s[i] * np.outer(spring, spring)
        c += p.c_s[i] * np.outer(spring, spring)
        bearing = np.zeros(11)
        bearing[[s, r]] = 1.0, -1.0
        k += p.k_r[i] * np.outer(bearing, bearing)
        k[r, r] += p.k_t[i]
        b[r, i] = p.k_t[i]
    k[1, 1] -= p.m_c * p.g * p.h_pc  # the body as a pendulum about its pitch and roll axes
    k[2, 2] -= p.m_c * p.g * p.h_rc
    return m, c, k, b


def random_response_rms(p, spec: RoadSpec, v: float) -> np.ndarray:
    """RMS of (z_c, theta, phi, body acceleration z_c'', front-left suspension deflection
    z_b - z_s) on the random road at speed v (m/s), in the frequency domain: each track's
    temporal PSD Gd(f/v)/v, the left/right cross-spectrum gamma(n)·Gd/v, the rear wheels the front
    ones delayed by the wheelbase/v."""
    m, c, k, b = full_car_matrices(p)
    f = np.geomspace(spec.n_min * v, spec.n_max * v, 8000)
    w, n = 2 * np.pi * f, f / v
    h = np.linalg.solve(-(w**2)[:, None, None] * m + 1j * w[:, None, None] * c + k, b)  # (f, 11, 4)
    sd_fl = np.zeros(11)
    sd_fl[[0, 1, 2, 3]] = 1.0, -p.a, p.T_f / 2, -1.0
    h = np.concatenate(
        [h[:, :3], -(w**2)[:, None, None] * h[:, :1], np.einsum("i,fij->fj", sd_fl, h)[:, None]], 1
    )
    delay = np.exp(-1j * w * p.wheelbase / v)
    ones, zeros = np.ones_like(delay), np.zeros_like(delay)
    h_left = np.einsum("fij,fj->fi", h, np.stack([ones, zeros, delay, zeros], 1))
    h_right = np.einsum("fij,fj->fi", h, np.stack([zeros, ones, zeros, delay], 1))
    gamma = track_coherence(spec, n)[:, None]
    s_track = (iso8608_psd(n, spec.effective_gd_n0, spec.n0, spec.waviness) / v)[:, None]
    s_out = (abs(h_left) ** 2 + abs(h_right) ** 2 + 2 * gamma * (h_left * h_right.conj()).real) * s_track
    return np.sqrt(np.trapezoid(s_out, f, axis=0))


@pytest.mark.slow
def test_passive_ride_on_the_isotropic_road_matches_the_linear_spectral_calculation():
    """148 s at 20 m/s on a 3000 m class B isotropic road (one period: every component's share
    is realised) against the independent frequency-domain RMS of the hand-written linear car:
    heave, pitch, roll, body acceleration, front-left suspension deflection."""
    v, spec = 20.0, RoadSpec(length=3000.0, seed=1, coherence_model="isotropic")
    veh = Vehicle(P, RoadProfile(spec), constant(v, 148.0))
    x_index = [IDX["zc"], IDX["pitch"], IDX["roll"], IDX["vzc"], IDX["zs_fl"]]
    rec = np.empty((148_000, 5))
    for k in range(rec.shape[0]):
        x = veh.state
        rec[k] = x[x_index]
        vx = x[IDX["vx"]]
        resist = 0.5 * P.air_density * P.drag_area * vx * vx + P.tyre.rolling_resistance * VP.m_total * VP.g
        veh.advance(k * 1e-3, 1e-3, np.full(4, resist * P.wheel_radius / 4 + 100.0 * (v - vx)), Z4)
    zc, theta, phi, vzc, zs_fl = rec[5000:].T  # after the start transient
    acc = np.diff(vzc) / 1e-3  # the difference quotient: 0.02 % low at the 11 Hz wheel hop
    sd_fl = zc - VP.a * theta + VP.T_f / 2 * phi - zs_fl
    simulated = np.sqrt([np.mean(x**2) for x in (zc, theta, phi, acc, sd_fl)])
    spectral = random_response_rms(VP, spec, v)
    print(f"heave/pitch/roll/acc/SD_fl RMS simulated {simulated}, spectral {spectral}")
    assert simulated == pytest.approx(spectral, rel=0.05)
    # The coherence matters: with independent tracks the same car rolls > 3x as much.
    independent = random_response_rms(VP, replace(spec, coherence_model="independent"), v)
    assert independent[2] > 3.0 * simulated[2] and independent[0] < 0.8 * simulated[0]
    # docs/model.md (passive against the paper): this car's SD per body acceleration at 20 m/s
    # is a property of the car (any road of the ISO shape), far from the paper's 0.73/0.62.
    ratio = 100 * spectral[4] / spectral[3]  # cm per m/s²
    assert 0.8 < ratio < 1.05 and ratio < 0.9 * (0.7319 / 0.6202)


@pytest.mark.slow
def test_steady_cornering_yaw_rate_matches_the_bicycle_model():
    v, delta = 15.0, 0.01
    sc = Scenario("turn", "fishhook", v, v, 30.0, steer_amplitude=delta, steer_rate=1.0, steer_dwell=20.0)
    veh = Vehicle(P, flat(), sc)
    yaw = []
    for k in range(3000):
        o = veh.outputs()
        yaw.append(o.yaw_rate)
        veh.advance(k * 1e-3, 1e-3, hold_speed(veh, o), Z4)
    o = veh.outputs()
    # linear bicycle model about the origin with the tyres' cornering stiffness at the static loads
    fz = static_loads(VP).tyre
    c_f, c_r = 2 * cornering_stiffness(fz[0], P.tyre), 2 * cornering_stiffness(fz[2], P.tyre)
    L = VP.wheelbase
    m_f, m_r = VP.m_total * VP.b / L, VP.m_total * VP.a / L
    k_us = m_f / c_f - m_r / c_r  # rad per m/s^2
    r_bicycle = v * delta / (L + k_us * v**2)
    assert o.yaw_rate == pytest.approx(r_bicycle, rel=0.05)
    assert abs(yaw[-1] - yaw[-500]) < 1e-3 * abs(yaw[-1])  # settled
    # signs: left turn, body rolls to the right (left side up), outer (right) wheels loaded
    assert o.yaw_rate > 0 and o.ay > 0 and o.roll > 0
    assert o.tire_load[1] > 0 > o.tire_load[0] and o.tire_load[3] > 0 > o.tire_load[2]
    assert o.ay == pytest.approx(v * o.yaw_rate, rel=0.02)
    assert 0 < o.rcf < 0.3 and o.steer == pytest.approx(delta)


def test_linear_uef_law_softens_the_stator_rotor_mode():
    k_e = 2.25e6

    def uef(t, e):
        return k_e * e

    veh = Vehicle(P, flat(), constant(0.0))
    ev, vec = np.linalg.eig(jacobian(veh, uef))
    j = int(np.argmax(ev.imag))
    f_meas, _ = free_decay(veh, ev[j], vec[:, j], 3e-5, uef)
    soft = np.linalg.eigvals(linear_model(replace(VP, k_r=VP.k_r - k_e)).A)
    f_theory = soft.imag.max() / (2 * np.pi)
    f_closed = math.sqrt((VP.k_r[0] - k_e) / M_EFF) / (2 * np.pi)
    print(f"stator-rotor with k_e = {k_e:.3g} N/m: measured {f_meas:.2f} Hz, linear model {f_theory:.2f} Hz")
    assert f_meas == pytest.approx(f_theory, rel=0.02)
    assert f_meas == pytest.approx(f_closed, rel=0.05)
    assert 60.0 < f_meas < 75.0


@pytest.mark.parametrize("ratio", [1.01, 1.3, 2.0])
def test_uef_stiffer_than_the_bearing_engages_the_contact_and_stays_finite(ratio):
    k_e = ratio * VP.k_r[0]

    def uef(t, e):
        return k_e * e

    veh = Vehicle(P, flat(), constant(0.0))
    x = veh.state
    x[IDX["zs_fl"]] = 1e-6  # a micron off centre: the bearing cannot hold it
    veh.set_state(x)
    contact, ecc_max = np.zeros(4), 0.0
    for _ in range(300):
        veh.advance(veh.t, 1e-3, Z4, Z4, uef)
        o = veh.outputs()
        contact = np.maximum(contact, o.contact)
        ecc_max = max(ecc_max, float(np.abs(o.ecc).max()))
        assert np.all(np.isfinite(veh.x))
    assert contact[0] == 1.0
    assert P.gap < ecc_max < 1.5 * P.gap  # held at the air-gap boundary by the stiff contact


def test_driven_hard_it_never_produces_nan():
    """Class F road at 25 m/s, random +-8 kN actuator forces and a UEF stiffer than the bearing:
    tyres lift off, the motors rub, and the state stays finite."""
    rng = np.random.default_rng(3)
    veh = Vehicle(P, RoadProfile(RoadSpec(road_class="F", seed=2)), constant(25.0))
    f0 = static_loads(VP).tyre

    def uef(t, e):
        return 1.5 * VP.k_r * e

    lifted = rubbed = False
    for k in range(1000):
        o = veh.outputs()
        assert np.all(np.isfinite([o.az, o.rcf, o.ax, o.ay])) and np.all(np.isfinite(o.ecc))
        assert np.all(o.tire_load >= -f0 - 1e-9)
        lifted |= bool(np.any(o.tire_load <= -f0 + 1e-9))
        rubbed |= bool(o.contact.max() == 1.0)
        veh.advance(k * 1e-3, 1e-3, hold_speed(veh, o), rng.uniform(-8e3, 8e3, 4), uef)
    assert np.all(np.isfinite(veh.x)) and lifted and rubbed
    assert np.abs(veh.ecc()).max() < 2 * P.gap


@pytest.mark.slow
def test_energy_is_conserved_without_dampers_road_and_horizontal_tyre_forces():
    """c_s = 0, flat road, vanishing friction and rolling resistance: the vertical motions couple to
    surge and sway only through the sprung mass's offset; total mechanical energy is constant."""
    tyre = MagicFormula(mu_x=1e-12, mu_y=1e-12, rolling_resistance=0.0)
    p = replace(P, vertical=replace(VP, c_s=0.0), tyre=tyre, h_max=5e-5)
    veh = Vehicle(p, flat(), constant(0.0))
    rng = np.random.default_rng(7)
    xv = np.zeros(22)
    xv[POS] = rng.uniform(-1, 1, len(POS)) * 3e-3
    for i in range(4):  # keep each motor well inside the gap
        xv[4 * i + 3] = xv[4 * i + 1] - rng.uniform(-2e-4, 2e-4)
    xv[[16, 18, 20]] = rng.uniform(-1, 1, 3) * 0.02
    veh.set_vertical_state(xv)
    v = p.vertical
    lev_th = np.array([-v.a, -v.a, v.b, v.b])
    lev_ph = np.array([v.T_f, -v.T_f, v.T_r, -v.T_r]) / 2

    def energy(x):
        g = {n: x[i] for n, i in IDX.items()}
        zs = np.array([g[f"zs_{c}"] for c in CORNERS])
        zr = np.array([g[f"zr_{c}"] for c in CORNERS])
        vzs = np.array([g[f"vzs_{c}"] for c in CORNERS])
        vzr = np.array([g[f"vzr_{c}"] for c in CORNERS])
        zb = g["zc"] + lev_th * g["pitch"] + lev_ph * g["roll"]
        kin = 0.5 * (v.m_c * g["vzc"] ** 2 + v.I_y * g["pitch_rate"] ** 2 + v.I_x * g["roll_rate"] ** 2)
        kin += 0.5 * np.sum(v.m_s * vzs**2 + v.m_r * vzr**2)
        kin += 0.5 * v.m_total * (g["vx"] ** 2 + g["vy"] ** 2) + 0.5 * v.I_z * g["yaw_rate"] ** 2
        # the sprung CG sits h_pc, h_rc above the pitch and roll axes: surge-pitch, sway-roll
        kin += v.m_c * (v.h_pc * g["vx"] * g["pitch_rate"] - v.h_rc * g["vy"] * g["roll_rate"])
        kin += 0.5 * p.spin_inertia * np.sum(np.array([g[f"omega_{c}"] for c in CORNERS]) ** 2)
        pot = 0.5 * np.sum(v.k_s * (zs - zb) ** 2 + v.k_r * (zs - zr) ** 2 + v.k_t * zr**2)
        pot -= 0.5 * v.m_c * v.g * (v.h_pc * g["pitch"] ** 2 + v.h_rc * g["roll"] ** 2)
        return kin + pot

    e0 = energy(veh.x)
    es = []
    for k in range(100):
        veh.advance(k * 1e-2, 1e-2, Z4, Z4)
        es.append(energy(veh.x))
    assert abs(veh.x[IDX["vy"]]) > 1e-5  # roll really drives sway
    assert np.max(np.abs(np.array(es) / e0 - 1.0)) < 1e-6


def test_hot_path_equals_the_vertical_force_functions():
    """The vehicle's matrix-based vertical accelerations equal vertical.generalised_forces / M."""
    rng = np.random.default_rng(11)
    veh = Vehicle(P, RoadProfile(RoadSpec(road_class="C", seed=4)), constant(12.0))
    for _ in range(5):
        x = veh.state
        x[IDX["distance"]] = rng.uniform(5, 200)
        for n in ("zs", "zr", "vzs", "vzr"):
            x[[IDX[f"{n}_{c}"] for c in CORNERS]] = rng.uniform(-1, 1, 4) * (3e-3 if n[0] == "z" else 0.1)
        for n in ("zc", "pitch", "roll", "vzc", "pitch_rate", "roll_rate", "vy", "yaw_rate"):
            x[IDX[n]] = rng.uniform(-1, 1) * 0.02
        for n in ("kappa", "alpha"):
            x[[IDX[f"{n}_{c}"] for c in CORNERS]] = rng.uniform(-1, 1, 4) * 0.05
        fa, fu = rng.uniform(-1e3, 1e3, 4), rng.uniform(-300, 300, 4)
        d = veh.derivatives(0.3, x, rng.uniform(0, 50, 4), fa, lambda t, e, fu=fu: fu, delta=0.02, store=True)
        dg = veh.diagnostics()
        q = x[[IDX[n] for n in ("zc", "pitch", "roll")] + [IDX[f"z{s}_{c}"] for s in "sr" for c in CORNERS]]
        qd = x[
            [IDX[n] for n in ("vzc", "pitch_rate", "roll_rate")]
            + [IDX[f"vz{s}_{c}"] for s in "sr" for c in CORNERS]
        ]
        f_sr = dg["f_stator_rotor"]  # the UEF plus the contact where |ecc| > gap
        assert np.any(f_sr != fu)  # some corners are in contact
        gf = generalised_forces(
            q,
            qd,
            fa,
            dg["zg"],
            f_sr,
            (dg["a_x"], dg["a_y"]),
            VP,
            static=static_loads(VP).tyre,
            f_ground=dg["f_ground"],
        )
        mass = np.concatenate([[VP.m_c, VP.I_y, VP.I_x], VP.m_s, VP.m_r])
        acc = d[
            [IDX[n] for n in ("vzc", "pitch_rate", "roll_rate")]
            + [IDX[f"vz{s}_{c}"] for s in "sr" for c in CORNERS]
        ]
        np.testing.assert_allclose(acc, gf / mass, rtol=1e-9, atol=1e-9)
        # and the planar balance: m a_x = sum F_x - drag - m_c h_pc theta'' - ... at r = yaw rate
        assert d[IDX["vx"]] == pytest.approx(dg["a_x"] + x[IDX["yaw_rate"]] * x[IDX["vy"]], rel=1e-12)


def test_acceleration_from_standstill_follows_the_closed_form():
    """Constant torque from rest on a flat road: (m + 4 I_w/R^2) v' = 4T/R - F_rr - F_air."""
    torque = 80.0
    veh = Vehicle(P, flat(), constant(0.0))
    pitch = []
    for k in range(2000):
        veh.advance(k * 1e-3, 1e-3, np.full(4, torque), Z4)
        pitch.append(veh.x[IDX["pitch"]])
    R, Iw, mf = P.wheel_radius, P.spin_inertia, P.tyre
    m_eq = VP.m_total + 4 * Iw / R**2

    def rhs(t, y):
        rr = mf.rolling_resistance * VP.m_total * VP.g * math.tanh(y[0] / mf.v_low)
        return [(4 * torque / R - rr - 0.5 * P.air_density * P.drag_area * y[0] ** 2) / m_eq]

    v_ref = solve_ivp(rhs, (0, 2.0), [0.0], rtol=1e-10, atol=1e-12).y[0, -1]
    o = veh.outputs()
    assert o.vx == pytest.approx(v_ref, rel=0.01)
    assert np.all(o.omega * R > o.vx)  # driving slip
    assert max(pitch[500:]) < 0  # forward acceleration pitches the nose up
    assert o.distance == pytest.approx(veh.x[IDX["x"]], rel=1e-9)


def test_macro_step_does_not_change_the_result():
    def run(h, t_end=0.14):
        veh = Vehicle(P, RoadProfile(RoadSpec(road_class="B", lead_in=0.5)), constant(20.0))
        out = {}
        n = round(t_end / h)
        for k in range(n):
            veh.advance(k * h, h, np.full(4, 20.0), np.array([50.0, -20.0, 10.0, 0.0]))
            t = round((k + 1) * h, 9)
            out[t] = np.concatenate([veh.ecc(), [veh.outputs().az]])
        return out

    a, b, c = run(1e-3), run(5e-4), run(7e-4)
    for t in (0.07, 0.14):
        np.testing.assert_allclose(a[t], b[t], rtol=1e-9, atol=1e-15)  # same 0.25 ms sub-steps
        # 0.7 ms: 3 sub-steps of 0.233 ms, agreeing to the RK4 error
        scale = np.abs(np.array([v for k, v in a.items() if k <= t])).max(axis=0)
        err = np.abs(a[t] - c[t]) / scale
        print(f"macro step 0.7 ms vs 1 ms at t = {t} s: relative deviation {err.max():.2e}")
        assert np.all(err < 1e-3)


def test_outputs_and_their_direct_feedthrough():
    rng = np.random.default_rng(5)
    veh = Vehicle(P, RoadProfile(RoadSpec(road_class="B")), constant(10.0))
    x = veh.state
    x[IDX["distance"]] = 40.0
    x[:22] = rng.uniform(-1, 1, 22) * 1e-3
    veh.set_state(x, t=1.5)
    fa = np.array([500.0, -300.0, 200.0, 100.0])
    o0, o1 = veh.outputs(), veh.outputs(fa)
    o2 = veh.outputs(fa, uef=lambda t, e: np.full(4, 1e3))
    for name in o0.__dataclass_fields__:
        a0, a1, a2 = (np.asarray(getattr(o, name)) for o in (o0, o1, o2))
        np.testing.assert_array_equal(a1, a2)  # nothing depends on the UEF directly
        if name in ("az", "rcf"):
            assert np.any(a0 != a1), name
        else:
            np.testing.assert_array_equal(a0, a1, err_msg=name)
    assert o1.az - o0.az == pytest.approx(fa.sum() / VP.m_c, rel=1e-9)
    zb = corner_heights(x[IDX["zc"]], x[IDX["pitch"]], x[IDX["roll"]], VP)
    zs = x[[IDX[f"zs_{c}"] for c in CORNERS]]
    zr = x[[IDX[f"zr_{c}"] for c in CORNERS]]
    zg = veh.road.corner_heights(40.0, VP.wheelbase)[0]
    np.testing.assert_allclose(o0.susp_defl, zb - zs, rtol=1e-12)
    np.testing.assert_allclose(o0.ecc, zs - zr, rtol=1e-12)
    f0 = static_loads(VP).tyre
    np.testing.assert_allclose(o0.tire_load, np.maximum(-VP.k_t * (zr - zg), -f0), rtol=1e-12)
    np.testing.assert_allclose(o0.zg, zg)
    assert o0.v_ref == 10.0 and o0.t == 1.5 and o0.vx == 10.0


def test_tyre_cannot_pull_and_the_wheel_falls_back():
    veh = Vehicle(P, flat(), constant(0.0))
    x = veh.state
    x[IDX["zr_fl"]] = x[IDX["zs_fl"]] = 0.03  # 3 cm up: k_t * 0.03 = 6 kN > static load
    veh.set_state(x)
    f0 = static_loads(VP).tyre
    assert veh.outputs().tire_load[0] == -f0[0]
    veh.derivatives(0.0, veh.x, Z4, Z4, no_uef, store=True)
    assert veh.diagnostics()["fz"][0] == 0.0
    low = []
    for _ in range(200):
        veh.advance(veh.t, 1e-3, Z4, Z4)
        low.append(veh.x[IDX["zr_fl"]])
    assert min(low) < 0.01  # it came back down onto the road


def test_rcf_reconstruction():
    assert rcf(0.0, 0.0, 0.0, 0.0, VP) == 0.0
    a_lift = VP.g * (VP.T_f + VP.T_r) / 4 / VP.h_c  # inner wheels lift (rigid car, no roll)
    assert rcf(0.0, 0.0, a_lift, 0.0, VP) == pytest.approx(1.0)
    assert rcf(0.0, 0.0, -a_lift, 0.0, VP) == pytest.approx(1.0)
    vals = [rcf(0.0, 0.0, a, 0.0, VP) for a in np.linspace(0, a_lift, 6)]
    assert np.all(np.diff(vals) > 0)
    assert rcf(0.02, 0.0, 3.0, 0.0, VP) > rcf(0.0, 0.0, 3.0, 0.0, VP)  # roll adds to the risk
    assert math.isfinite(rcf(0.5, 50.0, 80.0, 0.1, VP))


def test_parameters_and_calls_are_validated():
    with pytest.raises(TypeError):
        VehicleParams(wheel_radiuss=0.3)
    with pytest.raises(ValueError, match="contact is too fast for h_max.*m_eff"):
        VehicleParams(contact_stiffness=1e10)
    with pytest.raises(ValueError, match="h_max"):
        VehicleParams(h_max=2e-3)
    with pytest.raises(ValueError, match=r"h_max must be >= 1e-06 s"):  # 1e-9: a billion sub-steps a second
        VehicleParams(h_max=1e-9)
    with pytest.raises(ValueError):
        VehicleParams(wheel_radius=-0.3)
    veh = Vehicle(P, flat(), constant(5.0))
    with pytest.raises(ValueError, match="vehicle is at"):
        veh.advance(1.0, 1e-3, Z4, Z4)
    with pytest.raises(ValueError):
        veh.advance(0.0, 1e-3, np.full(4, np.nan), Z4)
    veh.advance(0.0, 1.3e-4, Z4, Z4)  # shorter than h_max: one sub-step
    assert veh.t == pytest.approx(1.3e-4)
    o = veh.outputs()
    assert np.all(o.omega == pytest.approx(5.0 / P.wheel_radius, rel=1e-3))


def test_leaving_the_models_range_fails_with_a_reason_instead_of_garbage():
    """A road 10⁷ × class B throws the body far beyond small angles and any suspension travel: the
    vehicle refuses to go on (the FMU then fails the step with this reason) and stays finite up
    to there; class B never comes near the limits."""
    from fmus.models.vehicle import MAX_BODY_ANGLE, MAX_SUSPENSION_DEFLECTION

    veh = Vehicle(P, RoadProfile(RoadSpec(gd_n0=1e3, seed=1)), constant(20.0, 2.0))
    with pytest.raises(FloatingPointError, match=r"left the model's range at t=.*(roll|pitch|suspension)"):
        for k in range(2000):
            o = veh.outputs()
            assert np.all(np.isfinite(veh.x))
            veh.advance(k * 1e-3, 1e-3, hold_speed(veh, o), Z4)
    roll, pitch = veh.x[STATE_NAMES.index("roll")], veh.x[STATE_NAMES.index("pitch")]
    assert abs(roll) <= MAX_BODY_ANGLE and abs(pitch) <= MAX_BODY_ANGLE
    assert np.all(np.abs(o.susp_defl) <= MAX_SUSPENSION_DEFLECTION)
