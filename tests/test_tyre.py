"""Magic Formula tyre: symmetry, peaks, stiffnesses, combined slip, signs, low speed, transient slip."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fmus.models.tyre import (
    MagicFormula,
    cornering_stiffness,
    longitudinal_stiffness,
    peak_forces,
    peak_slips,
    regularised_speed,
    rolling_resistance_moment,
    slip,
    transient_slip_rates,
    tyre_forces,
)

MF = MagicFormula()
kappas = st.floats(-1.0, 1.0)
alphas = st.floats(-0.6, 0.6)
loads = st.floats(200.0, 6000.0)


def fx(k, a, fz, mf=MF):
    return float(tyre_forces(k, a, fz, mf)[0])


def fy(k, a, fz, mf=MF):
    return float(tyre_forces(k, a, fz, mf)[1])


def mu_at(fz, mu0, mf=MF):
    return mu0 * (1.0 + mf.mu_load * (fz - mf.fz0) / mf.fz0)


def magic_formula(x, b, c, d, e):
    """Pacejka's eq. (the paper's eq. 25), written out independently."""
    return d * np.sin(c * np.arctan(b * x - e * (b * x - np.arctan(b * x))))


@settings(max_examples=300, deadline=None)
@given(kappas, alphas, loads)
def test_odd_in_own_slip_even_in_the_other(k, a, fz):
    fx0, fy0 = fx(k, a, fz), fy(k, a, fz)
    assert fx(-k, a, fz) == pytest.approx(-fx0, abs=1e-9)
    assert fy(k, -a, fz) == pytest.approx(-fy0, abs=1e-9)
    assert fx(k, -a, fz) == pytest.approx(fx0, abs=1e-9)
    assert fy(-k, a, fz) == pytest.approx(fy0, abs=1e-9)


@pytest.mark.parametrize("fz", [1000.0, 1974.0, 2150.0, 2333.0, 4000.0])
def test_pure_slip_is_the_magic_formula(fz):
    # B = K/(C·D) with the MF 5.2 stiffness laws, from the dataclass fields (independent of tyre.py).
    dx = mu_at(fz, MF.mu_x) * fz
    dy = mu_at(fz, MF.mu_y) * fz
    kx = MF.k_x * fz
    ky = MF.k_y1 * MF.fz0 * math.sin(2 * math.atan(fz / (MF.k_y2 * MF.fz0)))
    k = np.linspace(-1.0, 1.0, 401)
    a = np.linspace(-0.5, 0.5, 401)
    assert np.allclose(
        tyre_forces(k, 0 * k, np.full_like(k, fz), MF)[0],
        magic_formula(k, kx / (MF.c_x * dx), MF.c_x, dx, MF.e_x),
        rtol=1e-10,
        atol=1e-9,
    )
    # ISO sign: F_y = −MF(α).
    assert np.allclose(
        tyre_forces(0 * a, a, np.full_like(a, fz), MF)[1],
        -magic_formula(a, ky / (MF.c_y * dy), MF.c_y, dy, MF.e_y),
        rtol=1e-10,
        atol=1e-9,
    )


@pytest.mark.parametrize("fz", [800.0, 2150.0, 2333.0, 5000.0])
def test_peak_force_is_mu_times_load(fz):
    k = np.linspace(0.0, 1.0, 200001)
    a = np.linspace(0.0, 0.8, 200001)
    f = np.full_like(k, fz)
    peak_x = np.abs(tyre_forces(k, 0 * k, f, MF)[0]).max()
    peak_y = np.abs(tyre_forces(0 * a, a, f, MF)[1]).max()
    assert peak_x == pytest.approx(mu_at(fz, MF.mu_x) * fz, rel=1e-6)
    assert peak_y == pytest.approx(mu_at(fz, MF.mu_y) * fz, rel=1e-6)
    assert np.allclose(peak_forces(fz, MF), (peak_x, peak_y), rtol=1e-6)
    kp, ap = peak_slips(fz, MF)
    assert k[np.argmax(np.abs(tyre_forces(k, 0 * k, f, MF)[0]))] == pytest.approx(kp, abs=1e-4)
    assert a[np.argmax(np.abs(tyre_forces(0 * a, a, f, MF)[1]))] == pytest.approx(ap, abs=1e-4)


@pytest.mark.parametrize("fz", [500.0, 1974.0, 2333.0, 6000.0])
def test_linear_slopes_equal_the_stiffness_functions(fz):
    h = 1e-6
    dfy = (fy(0.0, h, fz) - fy(0.0, -h, fz)) / (2 * h)
    dfx = (fx(h, 0.0, fz) - fx(-h, 0.0, fz)) / (2 * h)
    assert -dfy == pytest.approx(float(cornering_stiffness(fz, MF)), rel=1e-6)
    assert dfx == pytest.approx(float(longitudinal_stiffness(fz, MF)), rel=1e-6)
    # MF 5.2 cornering-stiffness law, written independently.
    ky = MF.k_y1 * MF.fz0 * math.sin(2 * math.atan(fz / (MF.k_y2 * MF.fz0)))
    assert float(cornering_stiffness(fz, MF)) == pytest.approx(ky, rel=1e-12)


def test_cornering_stiffness_per_load_falls_with_load():
    # Load sensitivity: the more loaded front axle of the Table A3 car gets less stiffness per newton.
    fz = np.linspace(500.0, 5000.0, 50)
    assert np.all(np.diff(cornering_stiffness(fz, MF) / fz) < 0)


@settings(max_examples=400, deadline=None)
@given(kappas, alphas, loads)
def test_combined_slip_reduces_each_force_and_stays_in_the_friction_circle(k, a, fz):
    fxc, fyc = fx(k, a, fz), fy(k, a, fz)
    assert abs(fxc) <= abs(fx(k, 0.0, fz)) * (1 + 1e-12) + 1e-9
    assert abs(fyc) <= abs(fy(0.0, a, fz)) * (1 + 1e-12) + 1e-9
    d = mu_at(fz, MF.mu_x) * fz  # mu_x == mu_y by default: the ellipse is a circle
    assert MF.mu_x == MF.mu_y
    assert math.hypot(fxc, fyc) <= d * (1 + 1e-12)


def test_combined_slip_with_unequal_friction_stays_in_the_ellipse():
    mf = MagicFormula(mu_x=1.1, mu_y=0.9)
    rng = np.random.default_rng(3)
    k, a, fz = rng.uniform(-1, 1, 5000), rng.uniform(-0.6, 0.6, 5000), rng.uniform(100, 6000, 5000)
    fxc, fyc = tyre_forces(k, a, fz, mf)
    dx, dy = mu_at(fz, 1.1, mf) * fz, mu_at(fz, 0.9, mf) * fz
    used = (fxc / dx) ** 2 + (fyc / dy) ** 2
    assert np.all(used <= 1 + 1e-12)
    assert used.max() > 0.99  # large slips reach the ellipse: the bound is not trivially loose


def test_combined_slip_actually_interacts():
    # A cornering tyre loses lateral force when it also drives hard.
    assert abs(fy(0.1, 0.05, 2150.0)) < 0.8 * abs(fy(0.0, 0.05, 2150.0))
    assert abs(fx(0.05, 0.1, 2150.0)) < 0.8 * abs(fx(0.05, 0.0, 2150.0))


@pytest.mark.parametrize("fz", [0.0, -1.0, -1e4])
def test_no_load_no_force(fz):
    f = tyre_forces(np.array([0.1, -0.2, 0.0, 1.0]), np.array([0.05, 0.0, -0.3, 0.1]), np.full(4, fz), MF)
    assert not np.any(f[0]) and not np.any(f[1])
    assert cornering_stiffness(fz, MF) == 0 and longitudinal_stiffness(fz, MF) == 0
    assert np.all(np.asarray(peak_forces(fz, MF)) == 0)


def test_scalar_and_numpy_kernels_agree():
    rng = np.random.default_rng(5)
    k, a, fz = rng.uniform(-1, 1, 200), rng.uniform(-0.5, 0.5, 200), rng.uniform(-500, 6000, 200)
    k[:3] = 0.0
    a[1:4] = 0.0
    big = tyre_forces(k, a, fz, MF)  # numpy path
    for i in range(0, 200, 4):
        small = tyre_forces(k[i : i + 4], a[i : i + 4], fz[i : i + 4], MF)  # scalar path
        assert np.allclose(small[0], big[0][i : i + 4], rtol=1e-12, atol=1e-9)
        assert np.allclose(small[1], big[1][i : i + 4], rtol=1e-12, atol=1e-9)
    scalar = tyre_forces(0.05, -0.02, 2000.0, MF)
    assert np.shape(scalar[0]) == () and float(scalar[1]) > 0


def test_signs_follow_iso_8855():
    r = 0.3
    # Driving: tread faster than the hub → κ > 0 → F_x forward.
    k, a = slip(10.0, 0.0, 10.5 / r, r)
    assert k > 0 and fx(float(k), float(a), 2000.0) > 0
    # Braking: κ < 0, locked wheel κ = −1.
    assert float(slip(10.0, 0.0, 0.0, r)[0]) == pytest.approx(-1.0)
    # Wheel sliding to its left (v_y > 0): α > 0 and the force pushes it right.
    k, a = slip(20.0, 0.5, 20.0 / r, r)
    assert a > 0 and fy(float(k), float(a), 2000.0) < 0
    assert float(a) == pytest.approx(math.atan(0.5 / 20.0))
    # A left-steered front wheel, car going straight: v_y < 0 in the wheel frame → force to the left.
    delta = 0.05
    k, a = slip(20.0 * math.cos(delta), -20.0 * math.sin(delta), 20.0 / r, r)
    assert float(a) == pytest.approx(-delta) and fy(float(k), float(a), 2000.0) > 0


def test_no_nan_at_zero_speed():
    r = 0.3
    for vx, vy, w in [
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 3.0),
        (0.0, 0.2, 0.0),
        (-0.1, 0.0, 1.0),
        (1e-12, -1e-12, 0.0),
    ]:
        k, a = slip(vx, vy, w, r)
        assert math.isfinite(float(k)) and math.isfinite(float(a))
        f = tyre_forces(k, a, 2000.0, MF)
        assert all(math.isfinite(float(x)) for x in f)
    assert np.all(np.isfinite(slip(np.zeros(20), np.zeros(20), np.linspace(0, 5, 20), r)))
    assert float(slip(0.0, 0.0, 0.0, r)[0]) == 0.0


def test_regularised_speed_is_exact_above_v_low_and_c1():
    v_low = 0.5
    v = np.array([-3.0, -0.5, 0.5, 0.7, 20.0])
    assert np.array_equal(regularised_speed(v, v_low), np.abs(v))
    assert float(regularised_speed(0.0, v_low)) == pytest.approx(v_low / 2)
    h = 1e-7
    for v0 in (v_low, -v_low):
        left = (regularised_speed(v0, v_low) - regularised_speed(v0 - h, v_low)) / h
        right = (regularised_speed(v0 + h, v_low) - regularised_speed(v0, v_low)) / h
        assert float(left) == pytest.approx(float(right), abs=1e-5)
        assert float(regularised_speed(v0 - 1e-9, v_low)) == pytest.approx(abs(v0), abs=1e-8)


def test_transient_slip_steady_state_is_the_steady_slip():
    r = 0.3
    vx, vy, w = (
        np.array([20.0, 5.0, 0.2, 0.0]),
        np.array([0.3, -0.1, 0.05, 0.0]),
        np.array([67.0, 16.0, 1.0, 0.5]),
    )
    k, a = slip(vx, vy, w, r, v_low=MF.v_low)
    dk, da = transient_slip_rates(k, np.tan(a), vx, vy, w, r, MF)
    # zero as a difference of terms of the size of the speeds over the relaxation lengths
    scale = (np.abs(vx) + np.abs(vy) + np.abs(w * r)) / min(MF.sigma_kappa, MF.sigma_alpha)
    assert np.all(np.abs(dk) <= 1e-12 * scale)
    assert np.all(np.abs(da) <= 1e-12 * scale)


def test_transient_slip_relaxes_with_time_constant_sigma_over_v():
    # Constant inputs: closed form κ'(t) = κ_ss + (κ0 − κ_ss)·exp(−V·t/σ).
    r, vx, vy, w = 0.3, 8.0, 0.2, 8.2 / 0.3
    k_ss, a_ss = (float(x) for x in slip(vx, vy, w, r, v_low=MF.v_low))

    def rhs(_, y):
        return np.concatenate(transient_slip_rates(y[:1], y[1:], vx, vy, w, r, MF))

    t = np.linspace(0.0, 0.1, 11)
    sol = solve_ivp(rhs, (0.0, 0.1), [0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-12)
    assert np.allclose(sol.y[0], k_ss * (1 - np.exp(-vx * t / MF.sigma_kappa)), atol=1e-8)
    assert np.allclose(sol.y[1], math.tan(a_ss) * (1 - np.exp(-vx * t / MF.sigma_alpha)), atol=1e-8)


def test_rolling_resistance_moment():
    r = 0.3
    m = rolling_resistance_moment(
        np.array([2000.0, 2000.0, 2000.0, -5.0]), np.array([60.0, -60.0, 0.0, 60.0]), r, MF
    )
    assert m[0] == pytest.approx(MF.rolling_resistance * 2000.0 * r, rel=1e-9)
    assert m[1] == pytest.approx(-m[0]) and m[2] == 0.0 and m[3] == 0.0


def test_non_finite_inputs_raise():
    with pytest.raises(ValueError, match="kappa"):
        tyre_forces(np.array([np.nan, 0, 0, 0]), np.zeros(4), np.full(4, 2000.0), MF)
    with pytest.raises(ValueError, match="fz"):
        tyre_forces(np.zeros(40), np.zeros(40), np.full(40, np.inf), MF)
    with pytest.raises(ValueError, match="vx_wheel"):
        slip(np.nan, 0.0, 0.0, 0.3)
    with pytest.raises(ValueError, match="radius"):
        slip(1.0, 0.0, 0.0, -0.3)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"c_x": 2.5}, "c_x"),
        ({"c_y": 1.0}, "c_y"),
        ({"e_x": 1.0}, "e_x"),
        ({"e_y": -3.0}, "e_y"),
        ({"fz0": -1.0}, "fz0"),
        ({"mu_y": 0.0}, "mu_y"),
        ({"sigma_alpha": float("nan")}, "sigma_alpha"),
        ({"rolling_resistance": -0.01}, "rolling_resistance"),
        ({"mu_load": 1.5}, "mu_load"),
    ],
)
def test_bad_coefficients_raise_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        MagicFormula(**kw)


def test_unknown_keywords_raise():
    with pytest.raises(TypeError):
        MagicFormula(grip=1.0)
    with pytest.raises(TypeError):
        slip(1.0, 0.0, 3.0, 0.3, vlow=1.0)
