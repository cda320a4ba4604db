"""Motor geometry, tooth-coil winding and PM flux linkage (fmus/models/motor.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.models.motor import MU0, MotorGeometry, armature_field_angle, phase_currents, winding
from fmus.models.uef import UefModel, flux_linkage, no_load_harmonics, torque_constant

G = MotorGeometry()


def test_table_a1_defaults_and_derived_lengths():
    assert (G.slots, G.pole_pairs, G.turns_per_coil, G.parallel_branches) == (51, 23, 8, 1)
    assert G.r_rotor == pytest.approx(G.r_stator + G.air_gap + G.magnet_thickness, rel=1e-12)
    assert G.r_magnet == pytest.approx(0.1008)
    assert G.delta_ne == pytest.approx(0.0008 + 0.0025 / 1.1)  # ≈ 3.07 mm, paper eq. 5
    assert G.slot_angle == pytest.approx(0.00214 / 0.1)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"air_gap": 0.001}, "r_rotor must equal"),
        ({"remanence": -1.0}, "remanence must be a positive"),
        ({"axial_length": math.nan}, "axial_length must be a positive"),
        ({"slots": 50}, "multiple of 3"),
        ({"slots": 51.0}, "slots must be an integer"),
        ({"magnet_arc_ratio": 1.2}, "magnet_arc_ratio"),
        ({"slot_opening": 0.02}, "smaller than the slot pitch"),
        ({"parallel_branches": 2}, "parallel_branches"),
        ({"mu_r": 0.5}, "mu_r"),
    ],
)
def test_invalid_geometry_is_refused_with_a_clear_error(change, message):
    with pytest.raises(ValueError, match=message):
        MotorGeometry(**change)


def test_unknown_keyword_raises():
    with pytest.raises(TypeError):
        MotorGeometry(poles=46)


def test_winding_is_a_balanced_tooth_coil_winding():
    w = winding()
    assert np.bincount(w.phase, minlength=3).tolist() == [17, 17, 17]
    assert set(np.abs(w.sign)) == {1}
    # every tooth carries exactly one coil of Ns turns
    assert np.all(np.count_nonzero(w.turns, axis=0) == 1)
    assert np.all(np.abs(w.turns).sum(axis=0) == G.turns_per_coil)
    # the three phases are equal and 120° electrical apart, b ahead of a in the rotor direction
    s = w.phasors
    np.testing.assert_allclose(np.abs(s), abs(s[0]), rtol=1e-12)
    assert np.angle(s[1] / s[0]) == pytest.approx(2 * math.pi / 3)
    assert np.angle(s[2] / s[0]) == pytest.approx(-2 * math.pi / 3)
    assert w.phase_axis[0] == pytest.approx(0.0, abs=1e-12)  # phase a's axis on tooth 0 (α = 0)
    # each slot holds two coil sides, so the net slot conductors of all phases sum to zero
    np.testing.assert_allclose(w.slot_turns.sum(axis=0).sum(), 0.0, atol=1e-12 * np.abs(w.slot_turns).sum())


@pytest.mark.parametrize("slots, pole_pairs", [(51, 23), (12, 5), (9, 4), (39, 17)])
def test_winding_factor_matches_the_closed_form(slots, pole_pairs):
    g = MotorGeometry(slots=slots, pole_pairs=pole_pairs)
    w = winding(g)
    t = math.gcd(slots, pole_pairs)
    z = slots // (3 * t)  # coils per phase per machine period
    if (slots // t) % 2:  # odd number of slot phasors: they fan out over 60° in π/(3z) steps
        kd = math.sin(math.pi / 6) / (z * math.sin(math.pi / (6 * z)))
    else:  # even: coil phasors coincide in pairs
        kd = math.sin(math.pi / 6) / (z / 2 * math.sin(math.pi / (3 * z)))
    kp = abs(math.sin(pole_pairs * math.pi / slots))
    assert w.distribution_factor == pytest.approx(kd, rel=1e-12)
    assert w.pitch_factor == pytest.approx(kp, rel=1e-12)
    assert w.winding_factor == pytest.approx(kd * kp, rel=1e-12)


def test_table_a1_winding_factor():
    # docs/design.md quotes ≈ 0.955: that is the distribution factor; the pitch factor of the tooth
    # coil (162° electrical) brings the winding factor to 0.944
    w = winding()
    assert w.distribution_factor == pytest.approx(0.9551, abs=1e-4)
    assert w.winding_factor == pytest.approx(0.9438, abs=1e-4)


@given(theta=st.floats(0, 2 * math.pi), amplitude=st.floats(0.1, 150.0), phase=st.floats(-math.pi, math.pi))
@settings(max_examples=40, deadline=None)
def test_positive_sequence_turns_the_armature_field_with_the_rotor(theta, amplitude, phase):
    i = [amplitude * math.cos(theta + phase - s) for s in (0, 2 * math.pi / 3, -2 * math.pi / 3)]
    angle = armature_field_angle(*i)
    expected = (theta + phase) / G.pole_pairs
    # equal modulo one pole pair
    diff = (angle - expected) * G.pole_pairs
    assert math.remainder(diff, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_phase_a_alone_points_along_its_axis_and_d_current_along_the_rotor_d_axis():
    assert armature_field_angle(1.0, -0.5, -0.5) == pytest.approx(0.0, abs=1e-12)
    assert armature_field_angle(-1.0, 0.5, 0.5) * G.pole_pairs == pytest.approx(math.pi)
    for th in (0.3, 2.0, -1.0):
        d_axis = armature_field_angle(*phase_currents(10.0, 0.0, th)) * G.pole_pairs
        q_axis = armature_field_angle(*phase_currents(0.0, 10.0, th)) * G.pole_pairs
        assert math.remainder(d_axis - th, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        assert math.remainder(q_axis - th - math.pi / 2, 2 * math.pi) == pytest.approx(
            0.0, abs=1e-9
        )  # 90° ahead


def test_phase_currents_invert_the_amplitude_invariant_park_transform():
    a = np.exp(2j * np.pi / 3)
    for i_d, i_q, th in ((3.0, -7.0, 0.4), (0.0, 100.0, 5.0), (-20.0, 1.0, -2.0)):
        i_a, i_b, i_c = phase_currents(i_d, i_q, th)
        dq = 2 / 3 * (i_a + a * i_b + a * a * i_c) * np.exp(-1j * th)
        assert dq.real == pytest.approx(i_d) and dq.imag == pytest.approx(i_q)
        assert i_a + i_b + i_c == pytest.approx(0.0, abs=1e-12 * (abs(i_a) + abs(i_b) + abs(i_c)))


def test_no_load_fundamental_is_physically_sensible():
    for r in (G.r_stator, G.r_stator + G.air_gap / 2, G.r_magnet):
        _, b_r, b_t = no_load_harmonics(G, 1, r)
        assert 0.7 < abs(b_r[0]) < 1.05  # T, for Br = 1.044 T behind a 3.07 mm magnetic gap
    # at the stator iron the slotless field is purely radial, and a north pole points inward
    _, b_r, b_t = no_load_harmonics(G, 5, G.r_stator)
    assert b_r[0] < 0
    np.testing.assert_allclose(b_t, 0.0, atol=1e-12 * np.abs(b_r).max())  # scaled by the field


def test_subdomain_field_tends_to_the_magnetic_circuit_limit():
    # pole pitch ≫ gap (a 10 m machine, 100 pole pairs): the square-wave field behind the magnets
    # is Br·Tm/(Tm + μr·δ0), its fundamental 4/π times that
    big = MotorGeometry(slots=300, pole_pairs=100, r_stator=10.0, r_rotor=10.0033, slot_opening=0.02)
    for r in (big.r_stator, big.r_stator + big.air_gap / 2, big.r_magnet):
        _, b_r, _ = no_load_harmonics(big, 1, r)
        assert abs(b_r[0]) == pytest.approx(_circuit_fundamental(big), rel=2e-3)
    # and curvature/leakage of the real 46-pole motor lowers it by more than that
    _, b_r, _ = no_load_harmonics(G, 1, G.r_stator)
    assert abs(b_r[0]) < 0.99 * _circuit_fundamental(G)


def _circuit_fundamental(g: MotorGeometry) -> float:
    return 4 / math.pi * g.remanence * g.magnet_thickness / (g.magnet_thickness + g.mu_r * g.air_gap)


def test_no_load_field_is_divergence_and_curl_free_in_the_gap():
    # div B = ∂(r B_r)/∂r + ∂B_θ/∂α = 0 and curl H = ∂(r B_θ)/∂r − ∂B_r/∂α = 0, per harmonic
    r, dr = G.r_stator + 0.0003, 1e-7
    n, b_r, b_t = no_load_harmonics(G, 6, r)
    _, b_r1, b_t1 = no_load_harmonics(G, 6, r + dr)
    _, b_r0, b_t0 = no_load_harmonics(G, 6, r - dr)
    k = n * G.pole_pairs
    d_rbr = ((r + dr) * b_r1 - (r - dr) * b_r0) / (2 * dr)
    d_rbt = ((r + dr) * b_t1 - (r - dr) * b_t0) / (2 * dr)
    np.testing.assert_allclose(d_rbr + k * b_t, 0.0, atol=1e-6 * np.abs(k * b_t).max())
    np.testing.assert_allclose(d_rbt + k * b_r, 0.0, atol=1e-6 * np.abs(k * b_r).max())


def _tooth_flux_linkage(model: UefModel, radius: float, theta_e: float, slotted: bool) -> np.ndarray:
    """Phase flux linkages by quadrature of the model's field over each tooth (slot centre to
    slot centre), inward flux positive."""
    fld = model.field(0.0, theta_e=theta_e, radius=radius, slotted=slotted)
    per = model.n_angle // G.slots
    # grid point i belongs to tooth round(i/per) (tooth j spans α_j ± pitch/2); points exactly on
    # a slot centre are shared half and half
    flux_density = -fld.b_r * radius * G.axial_length * (2 * np.pi / model.n_angle)
    tooth_flux = np.zeros(G.slots)
    for i in range(per // 2 + 1):
        share = 0.5 if 2 * i == per else 1.0
        j = np.arange(G.slots)
        tooth_flux += share * flux_density[(j * per + i) % model.n_angle]
        if i:
            tooth_flux += share * flux_density[(j * per - i) % model.n_angle]
    return winding().turns @ tooth_flux


@pytest.mark.parametrize("slotted", [False, True])
def test_flux_linkage_from_field_quadrature_and_winding(slotted):
    # independent route: grid quadrature of the model's own field just above the stator surface,
    # phase by phase, against the contour-integrated tooth window of flux_linkage()
    model = UefModel(n_harmonics=2, n_angle=51 * 400, slotting=slotted)
    radius = G.r_stator * math.exp(0.01 * math.log(G.r_rotor / G.r_stator))  # 0.03 mm above
    thetas = 2 * np.pi * np.arange(8) / 8
    psi = np.array([_tooth_flux_linkage(model, radius, th, slotted) for th in thetas])  # (8, 3)
    fundamental = 2 * np.fft.fft(psi, axis=0)[1] / len(thetas)  # A·e^{−jφ} for A·cos(θ − φ)
    expected = flux_linkage(slotting=slotted)
    # ψ_a = ψf·cos θ, ψ_b = ψf·cos(θ − 2π/3), ψ_c = ψf·cos(θ + 2π/3)
    np.testing.assert_allclose(np.abs(fundamental), expected, rtol=2e-3)
    np.testing.assert_allclose(np.angle(fundamental), [0.0, -2 * np.pi / 3, 2 * np.pi / 3], atol=1e-6)


def test_flux_linkage_value_and_torque_constant():
    psi = flux_linkage()
    w = winding()
    _, b_r, _ = no_load_harmonics(G, 1, G.r_stator)
    # the slotless value is the textbook ψ = N_ph·k_w·(2/p)·L·Rs·B1
    closed = w.series_turns * w.winding_factor * 2 / G.pole_pairs * G.axial_length * G.r_stator * abs(b_r[0])
    assert flux_linkage(slotting=False) == pytest.approx(closed, rel=1e-12)
    assert psi == pytest.approx(0.0635, rel=0.05)  # docs/design.md's independent estimate
    assert torque_constant() == pytest.approx(1.5 * 23 * psi)


def test_torque_from_maxwell_stress_matches_flux_linkage_in_the_slotless_model():
    # energy consistency of field, winding and phase convention: ⟨T⟩ = 1.5·p·ψ·i_q, where the
    # current sheet spread over the slot opening links the fundamental with sinc(p·θs/2)
    model = UefModel(n_harmonics=6, n_angle=51 * 40, slotting=False)
    thetas = 2 * np.pi * np.arange(24) / 24

    def mean_torque(i_d, i_q):
        torque = []
        for th in thetas:
            fld = model.field(0.0, *phase_currents(i_d, i_q, th), th)
            # torque on the rotor in the direction of rotation (+α): minus the stator's
            stress = fld.b_r * fld.b_t / MU0
            torque.append(-G.axial_length * model.radius**2 * stress.mean() * 2 * np.pi)
        return np.mean(torque)

    x = G.pole_pairs * G.slot_angle / 2
    psi = flux_linkage(slotting=False) * math.sin(x) / x
    assert mean_torque(0.0, 20.0) == pytest.approx(1.5 * G.pole_pairs * psi * 20.0, rel=1e-6)
    assert mean_torque(0.0, -5.0) == pytest.approx(1.5 * G.pole_pairs * psi * -5.0, rel=1e-6)
    assert abs(mean_torque(30.0, 0.0)) < 1e-6 * 1.5 * G.pole_pairs * psi * 30.0


def test_armature_field_of_a_positive_coil_current_points_inward_on_its_tooth():
    model = UefModel(n_harmonics=4, n_angle=51 * 40, slotting=False)
    fld = model.field(0.0, 1.0, -0.5, -0.5)  # phase a's axis is tooth 0 (α = 0)
    pm = model.field(0.0, theta_e=0.0)
    assert fld.b_r[0] < 0 and pm.b_r[0] < 0  # same direction as a north pole at theta_e = 0
