"""Air-gap field and unbalanced electromagnetic force (fmus/models/uef.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fmus.models.motor import MU0, MotorGeometry, phase_currents
from fmus.models.uef import (
    SlotPermeance,
    UefModel,
    cached_model,
    carter_deficit,
    eccentricity_integrals,
    tooth_window,
    uef_characteristic,
)

G = MotorGeometry()
DELTA0 = G.air_gap


@pytest.fixture(scope="module")
def model() -> UefModel:
    return cached_model(G)


@pytest.fixture(scope="module")
def full() -> UefModel:
    return UefModel(G, fast=False)


@pytest.fixture(scope="module")
def slotless() -> UefModel:
    return UefModel(G, slotting=False, n_harmonics=8, n_angle=51 * 40)


def harmonics(values: np.ndarray) -> np.ndarray:
    """Complex Fourier coefficients c_k of samples over [0, 2π): values ≈ Σ c_k e^{jkθ}."""
    return np.fft.fft(values) / len(values)


THETAS = 2 * np.pi * np.arange(48) / 48


# -- slot permeance ----------------------------------------------------------------------------


@given(height=st.floats(0.03, 0.97))
@settings(max_examples=12, deadline=None)
def test_permeance_loses_carters_flux_at_every_height(height):
    # flux conservation: over a slot pitch, ∫(1 − λa) dθ is the Carter deficit γ·g for any radius
    perm = SlotPermeance.from_geometry(G)
    pitch = G.slot_pitch
    theta = (np.arange(1024) + 0.5) / 1024 * pitch - pitch / 2
    lam = perm.relative(theta, height * perm.gap, pitch)
    deficit = np.sum(1 - lam.real) * pitch / len(theta)
    assert deficit == pytest.approx(carter_deficit(perm.gap, G.slot_angle), rel=2e-4)


def test_permeance_shape_over_a_slot():
    perm = SlotPermeance.from_geometry(G)
    pitch = G.slot_pitch
    theta = np.linspace(-pitch / 2, pitch / 2, 401)
    lam = perm.relative(theta, 0.1 * perm.gap, pitch)
    # mirror symmetry about the slot centre: λa even, λb odd
    np.testing.assert_allclose(lam.real, lam.real[::-1], atol=1e-10)
    np.testing.assert_allclose(lam.imag, -lam.imag[::-1], atol=1e-10)
    # a dip over the opening, fringing flux concentrated at the tooth tips
    assert lam.real[200] < 0.8 and lam.real.max() > 1.0
    # flux from the teeth leans towards the slot: B_θ = −B_r,k·λb < 0 on the +θ side
    assert np.all(lam.imag[201:-1] > 0)
    # far from the slot (mid-tooth) the gap is smooth: λ → 1
    assert abs(lam[0] - 1) < 2e-3
    # at the rotor iron the slot's effect is weak and smooth
    top = perm.relative(theta, 0.98 * perm.gap, pitch)
    assert 0.9 < top.real.min() and top.real.max() < 1.0 + 1e-9


def test_tooth_window_is_path_independent_and_reduces_to_carter():
    perm = SlotPermeance.from_geometry(G)
    pitch, p = G.slot_pitch, G.pole_pairs
    a = tooth_window(perm, p, pitch, height=0.25 * perm.gap)
    b = tooth_window(perm, p, pitch, height=0.7 * perm.gap)
    assert a == pytest.approx(b, rel=1e-10)
    # uniform field (k = 0): a tooth collects its pitch minus Carter's deficit
    assert tooth_window(perm, 0, pitch) == pytest.approx(
        pitch - carter_deficit(perm.gap, G.slot_angle), rel=1e-6
    )


def test_slotted_field_bends_towards_the_tooth_tips(model):
    # B_r + jB_θ = (B_r,k + jB_θ,k)·conj(λ): over a slot opening the field lines lean away from the
    # slot centre towards the tips, B_θ − λa·B_θ,k = −λb·B_r,k with λb > 0 on the +α side
    slotted = model.field(0.0, theta_e=0.0)
    plain = model.field(0.0, theta_e=0.0, slotted=False)
    per = model.n_angle // G.slots
    slot_centres = per // 2 + per * np.arange(G.slots)  # slot j centre at (j + 1/2)·pitch
    j = slot_centres[np.argmax(np.abs(plain.b_r[slot_centres]))]
    lam = model._fields.lam
    side = np.arange(1, per // 6)  # inside the opening, +α side
    bend = slotted.b_t[j + side] - lam[j + side].real * plain.b_t[j + side]
    assert np.all(np.sign(bend) == -np.sign(plain.b_r[j]))
    bend = slotted.b_t[j - side] - lam[j - side].real * plain.b_t[j - side]
    assert np.all(np.sign(bend) == np.sign(plain.b_r[j]))


# -- eccentricity weights ----------------------------------------------------------------------


@pytest.mark.parametrize("eps", [-0.26, -0.05, 0.0, 0.1, 0.26, 0.6])
def test_eccentricity_integrals_against_quadrature(eps):
    m = np.arange(8)
    alpha = 2 * np.pi * np.arange(4096) / 4096
    quad = np.mean(np.cos(np.outer(alpha, m)) / (1 - eps * np.cos(alpha))[:, None] ** 2, axis=0)
    value, deriv = eccentricity_integrals(eps, m)
    np.testing.assert_allclose(value, quad, rtol=1e-10, atol=1e-14)
    h = 1e-6
    numeric = (eccentricity_integrals(eps + h, m)[0] - eccentricity_integrals(eps - h, m)[0]) / (2 * h)
    np.testing.assert_allclose(deriv, numeric, rtol=1e-6, atol=1e-9)


# -- no-load force against eccentricity ------------------------------------------------------


def test_no_eccentricity_no_current_almost_no_force(model, slotless):
    f_01 = model.evaluate(1e-4, 0, 0, 0, 0).force
    forces = np.array([model.evaluate(0.0, 0, 0, 0, th)[:2] for th in THETAS])
    # the 51-slot/46-pole field has no symmetry: slot and pole harmonics leave a small pull
    # rotating at 20·theta_e (46·10 − 51·9 = 1), ≈ 1.5 % of the force at 0.1 mm
    assert np.abs(forces).max() < 0.02 * f_01
    spectrum = harmonics(forces[:, 0] + 1j * forces[:, 1])
    assert np.argmax(np.abs(spectrum)) in (20, 48 - 20)
    # the slotless field has orders 23·odd only: no pull at all
    assert np.abs([slotless.evaluate(0.0, 0, 0, 0, th).force for th in THETAS[:8]]).max() < 1e-9 * f_01


@given(e=st.floats(1e-7, DELTA0), theta=st.floats(0, 2 * math.pi))
@settings(max_examples=30, deadline=None)
def test_force_is_odd_in_eccentricity_apart_from_the_slot_pull(model, e, theta):
    plus, minus, zero = (model.evaluate(x, 0, 0, 0, theta).force for x in (e, -e, 0.0))
    assert plus > minus  # the UEF pulls the stator further off centre
    if e > 2e-5:  # beyond the ±3.2 N slot pull
        assert plus > 0 > minus
    # even part: the eccentricity-free slot pull weighted by (1 − ε²)^−1.5
    eps = e / G.delta_ne
    assert (plus + minus) / 2 == pytest.approx(
        zero / (1 - eps**2) ** 1.5, abs=1e-4 * (plus - minus) / 2 + 1e-9
    )


def test_slotless_force_is_exactly_odd(slotless):
    for e in (1e-5, 3e-4, DELTA0):
        assert slotless.evaluate(-e, 0, 0, 0, 0.4).force == pytest.approx(
            -slotless.evaluate(e, 0, 0, 0, 0.4).force
        )


@given(theta=st.floats(0, 2 * math.pi))
@settings(max_examples=10, deadline=None)
def test_force_grows_monotonically_up_to_the_air_gap(model, theta):
    e = np.linspace(-DELTA0, DELTA0, 81)
    force, _, stiffness = model.evaluate_many(e, 0.0, 0.0, 0.0, theta)
    assert np.all(np.diff(force) > 0)
    assert np.all(stiffness > 0)


def test_small_eccentricity_slope_matches_the_uniform_field_limit(model):
    # eq. 10 with B·(1 − ε cos α)^−1 and ⟨·⟩ over α: dF/de = π·L·r·⟨B_r² − B_θ²⟩/(μ0·δne)
    slopes, closed = [], []
    for th in THETAS[::6]:
        fld = model.field(0.0, theta_e=th)
        closed.append(
            math.pi * G.axial_length * model.radius * np.mean(fld.b_r**2 - fld.b_t**2) / (MU0 * G.delta_ne)
        )
        slopes.append(model.evaluate(0.0, 0, 0, 0, th).stiffness)
    np.testing.assert_allclose(slopes, closed, rtol=0.10)
    np.testing.assert_allclose(slopes, closed, rtol=0.01)  # tighter: the field has no 2nd-order content


def test_reference_numbers_of_design(model):
    # docs/design.md §12, independent calculation: ≈ 2.25 MN/m at zero current near zero eccentricity, and
    # F(0.8 mm) ≈ 1.11 × the linear extrapolation, F ∝ ε/(1 − ε²)^1.5
    k0 = np.mean([model.evaluate(0.0, 0, 0, 0, th).stiffness for th in THETAS])
    assert k0 == pytest.approx(2.25e6, rel=0.08)
    f08 = np.mean([model.evaluate(DELTA0, 0, 0, 0, th).force for th in THETAS])
    eps = DELTA0 / G.delta_ne
    assert f08 / (k0 * DELTA0) == pytest.approx((1 - eps**2) ** -1.5, rel=2e-3)


def test_force_scales_with_the_square_of_the_remanence():
    weak = UefModel(MotorGeometry(remanence=0.8), n_harmonics=8, n_angle=51 * 40)
    strong = UefModel(MotorGeometry(remanence=1.6), n_harmonics=8, n_angle=51 * 40)
    assert strong.evaluate(2e-4, 0, 0, 0, 0.3).force == pytest.approx(
        4 * weak.evaluate(2e-4, 0, 0, 0, 0.3).force
    )


# -- currents ---------------------------------------------------------------------------------


def test_rotating_force_at_twice_the_electrical_frequency_is_proportional_to_current(model):
    per_ampere = []
    for current in (5.0, 50.0, 150.0):
        f = np.array([model.evaluate(0.0, *phase_currents(0.0, current, th), th)[:2] for th in THETAS])
        spectrum = harmonics(f[:, 0] + 1j * f[:, 1])
        # a force vector turning at 2·f_e in the rotor's direction (+α), even at zero eccentricity
        assert np.argmax(np.abs(spectrum)) == 2
        per_ampere.append(abs(spectrum[2]) / current)
    # linear in current; the armature's own 23rd × 24th harmonics add a quadrature term ∝ I²
    np.testing.assert_allclose(per_ampere, per_ampere[0], rtol=0.03)
    assert 1.2 < per_ampere[0] < 2.5  # N/A; docs/design.md's independent estimate ≈ 1.6


def test_odd_part_in_current_is_exactly_linear(full):
    th, e = 0.9, 3e-4
    i = np.array(phase_currents(0.0, 1.0, th))

    def odd(scale):
        return (full.evaluate(e, *(scale * i), th).force - full.evaluate(e, *(-scale * i), th).force) / 2

    assert odd(100.0) == pytest.approx(100 * odd(1.0), rel=1e-9)


def test_d_current_strengthens_or_weakens_the_magnets_field(model):
    # conventions: i_d > 0 drives flux along the rotor d-axis (with the magnets' north poles)
    theta = THETAS[::4]
    pull = {}
    for i_d in (-100.0, 0.0, 100.0):
        i_a, i_b, i_c = phase_currents(i_d, 0.0, theta)
        pull[i_d] = model.evaluate_many(0.0, i_a, i_b, i_c, theta)[2].mean()  # stiffness at e = 0
    assert pull[-100.0] < 0.7 * pull[0.0] and pull[100.0] > 1.3 * pull[0.0]


def test_q_current_increases_the_mean_pull():
    table = uef_characteristic([2e-4], [0.0, 100.0])
    assert table.force_mean[1, 0] > table.force_mean[0, 0]
    assert table.force_max[1, 0] - table.force_min[1, 0] > 300  # ±1.9 N/A rotating force at 100 A


# -- stiffness, clamping, fast path ------------------------------------------------------------


@given(
    e=st.floats(-0.95 * DELTA0, 0.95 * DELTA0),
    i_d=st.floats(-150, 150),
    i_q=st.floats(-150, 150),
    theta=st.floats(0, 2 * math.pi),
)
@settings(max_examples=40, deadline=None)
def test_stiffness_is_the_derivative_of_the_force(model, e, i_d, i_q, theta):
    i = phase_currents(i_d, i_q, theta)
    h = 1e-7
    numeric = (model.evaluate(e + h, *i, theta).force - model.evaluate(e - h, *i, theta).force) / (2 * h)
    assert model.evaluate(e, *i, theta).stiffness == pytest.approx(numeric, rel=0.01)


@given(
    e=st.floats(-DELTA0, DELTA0),
    i_a=st.floats(-150, 150),
    i_b=st.floats(-150, 150),
    i_c=st.floats(-150, 150),
    theta=st.floats(0, 2 * math.pi),
)
@settings(max_examples=40, deadline=None)
def test_fast_path_matches_the_full_computation(model, full, e, i_a, i_b, i_c, theta):
    # bound: 0.5 % of the force at the operating point, or of 1 N where the force is smaller
    fast, slow = model.evaluate(e, i_a, i_b, i_c, theta), full.evaluate(e, i_a, i_b, i_c, theta)
    scale = max(abs(slow.force), 1.0)
    assert abs(fast.force - slow.force) <= 0.005 * scale
    assert abs(fast.force_x - slow.force_x) <= 0.005 * max(abs(slow.force_x), 1.0)
    assert abs(fast.stiffness - slow.stiffness) <= 0.005 * abs(slow.stiffness)
    # in fact the two agree to rounding: the fast path is exact, not a fit
    assert fast.force == pytest.approx(slow.force, rel=1e-7, abs=1e-6)


@given(
    e=st.floats(-DELTA0, DELTA0),
    i_d=st.floats(-150, 150),
    i_q=st.floats(-150, 150),
    theta=st.floats(0, 2 * math.pi),
)
@settings(max_examples=25, deadline=None)
@example(e=4e-5, i_d=-150.0, i_q=150.0, theta=math.pi / 2)  # the largest d2 error found: 1.0e-4
@example(e=1.6e-5, i_d=0.0, i_q=80.0, theta=1.875)  # 2.0e-5, which the old 2e-5 bound missed
def test_higher_derivatives_fast_differences_against_the_exact_path(model, full, e, i_d, i_q, theta):
    """The fast path's d2/d3 (central differences of its closed-form dF/dε) against the
    quadrature path's analytic ones (docs/model.md: d2 to 2e-4 of its scale, d3 to 2e-5), and the
    first one is the stiffness. d2's scale is floored at 1e-3 of the stiffness per air gap, where
    d2 itself passes through zero."""
    i = phase_currents(i_d, i_q, theta)
    fast, slow = model.evaluate(e, *i, theta), full.evaluate(e, *i, theta)
    assert fast.dforce_de == fast.stiffness and slow.dforce_de == slow.stiffness
    scale2 = max(abs(slow.d2force_de2), 1e-3 * abs(slow.stiffness) / DELTA0)
    assert abs(fast.d2force_de2 - slow.d2force_de2) <= 2e-4 * scale2
    assert fast.d3force_de3 == pytest.approx(slow.d3force_de3, rel=2e-5)
    assert fast.ecc_eval == slow.ecc_eval == e


def test_vectorised_evaluation_equals_the_scalar_one(model):
    e = np.array([0.0, 1e-4, -5e-4, 2e-3])
    i = np.array([[0, 0, 0], [30, -10, -20], [150, -75, -75], [1, 2, 3]], dtype=float)
    th = np.array([0.0, 1.0, 4.0, 6.0])
    force, force_x, stiffness = model.evaluate_many(e, i[:, 0], i[:, 1], i[:, 2], th)
    for j in range(4):
        r = model.evaluate(e[j], *i[j], th[j])
        assert (force[j], force_x[j], stiffness[j]) == pytest.approx(
            (r.force, r.force_x, r.stiffness), rel=1e-12
        )


def test_eccentricity_beyond_the_air_gap_is_clamped(model):
    at = model.evaluate(DELTA0, 10, -5, -5, 1.0)
    assert at.clamped and at.stiffness > 0 and at.eps == pytest.approx(DELTA0 / G.delta_ne)
    inside = model.evaluate(0.999 * DELTA0, 10, -5, -5, 1.0)
    assert not inside.clamped
    for e in (1.01 * DELTA0, 0.01, 1e6):
        out = model.evaluate(e, 10, -5, -5, 1.0)
        assert out.clamped and out.force == at.force and out.stiffness == 0.0 and math.isfinite(out.force_x)
        neg = model.evaluate(-e, 10, -5, -5, 1.0)
        assert neg.clamped and neg.force == model.evaluate(-DELTA0, 10, -5, -5, 1.0).force
    with pytest.raises(ValueError, match="finite"):
        model.evaluate(math.nan, 0, 0, 0, 0)
    with pytest.raises(ValueError, match="finite"):
        model.evaluate(0, math.inf, 0, 0, 0)


# -- convergence ------------------------------------------------------------------------------


def test_force_and_field_converge_with_harmonics():
    reference = UefModel(n_harmonics=24, n_angle=51 * 120)
    args = (4e-4, 40.0, -30.0, -10.0, 0.7)
    f_ref = reference.evaluate(*args).force
    b_ref = reference.field(*args)
    force_err, field_err = [], []
    for n in (1, 2, 4, 8):
        m = UefModel(n_harmonics=n, n_angle=51 * 120)
        force_err.append(abs(m.evaluate(*args).force / f_ref - 1))
        b = m.field(*args)
        field_err.append(np.sqrt(np.mean((b.b_r - b_ref.b_r) ** 2 + (b.b_t - b_ref.b_t) ** 2)))
    # observed (n = 1, 2, 4, 8): field error 0.24, 0.13, 0.051, 0.013 T, an order rising from 0.9
    # to 1.9 and beyond (2.8 from 8 to 12) as the harmonics' radial decay sets in; force error
    # 7e-2, 1.5e-2, 2.8e-3, 7.9e-4 (4e-6 at n = 12)
    assert np.all(np.diff(field_err) < 0) and np.all(np.diff(force_err) < 0)
    assert field_err[-1] < 0.1 * field_err[0] and force_err[-1] < 1e-3
    assert math.log2(field_err[2] / field_err[3]) > 1.5


def test_force_converges_spectrally_with_the_angular_grid():
    args = (4e-4, 40.0, -30.0, -10.0, 0.7)
    reference = UefModel(n_harmonics=2, n_angle=51 * 320).evaluate(*args).force
    points = (6, 12, 24, 48, 96)  # per slot pitch
    errors = [
        abs(UefModel(n_harmonics=2, n_angle=51 * n).evaluate(*args).force / reference - 1) for n in points
    ]
    # observed 1.3e-2, 2.2e-3, 5.8e-5, 2.8e-6, 7e-10: exponential, not algebraic, convergence
    assert np.all(np.diff(errors) < 0)
    assert errors[-1] < 1e-8
    assert errors[0] / errors[2] > 100 and errors[2] / errors[4] > 1e4


def test_unknown_keyword_and_bad_settings_raise():
    with pytest.raises(TypeError):
        UefModel(n_points=100)
    with pytest.raises(ValueError, match="n_angle"):
        UefModel(n_angle=1000)
    with pytest.raises(ValueError, match="radius"):
        UefModel(radius=0.2)
