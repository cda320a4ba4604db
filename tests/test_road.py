"""ISO 8608 road: spectra against the ISO formula, track geometry, determinism, coherence, inputs."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.models.road import (
    COHERENCE_MODELS,
    ISO8608_GD_N0,
    RoadProfile,
    RoadSpec,
    isotropic_coherence,
    road_from_parameters,
    road_to_parameters,
)

WHEELBASE = 0.795 + 0.975  # a + b, Table A3


@cache
def profile(**kw) -> RoadProfile:
    return RoadProfile(RoadSpec(**kw))


def iso_band_variance(gd_n0: float, lo: float, hi: float, n0: float = 0.1, w: float = 2.0) -> float:
    """∫_lo^hi Gd(n0)·(n/n0)^(−w) dn: the one-sided ISO 8608 PSD, integrated (test's own formula)."""
    return gd_n0 * n0**w * (lo ** (1 - w) - hi ** (1 - w)) / (w - 1)


def octave_periodogram(p: RoadProfile, track: int, dx: float = 0.05):
    """(lo, hi, variance in the band) per octave from n_min, from the one-period periodogram of the
    public ``height`` sampled over [0, length)."""
    m = int(round(p.length / dx))
    m += m % 2
    s = np.arange(m) * p.length / m
    x = np.fft.rfft(p.height(track, s)) / m
    n = np.arange(x.size) / p.length
    power = 2.0 * np.abs(x) ** 2  # one-sided: variance of a cosine of amplitude A is A²/2 = 2|X|²
    power[0] = 0.0
    out = []
    lo = p.spec.n_min
    while 2 * lo <= p.spec.n_max:
        band = (n >= lo) & (n < 2 * lo)
        out.append((lo, 2 * lo, power[band].sum()))
        lo *= 2
    return out


def test_iso_classes_are_geometric_means_four_times_apart():
    assert list(ISO8608_GD_N0) == list("ABCDEFGH")
    assert ISO8608_GD_N0["A"] == pytest.approx(16e-6)
    assert ISO8608_GD_N0["B"] == pytest.approx(64e-6)
    assert ISO8608_GD_N0["C"] == pytest.approx(256e-6)
    values = list(ISO8608_GD_N0.values())
    assert np.allclose(np.array(values[1:]) / values[:-1], 4.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("track", [0, 1])
@pytest.mark.parametrize("model", ["independent", "isotropic"])
def test_class_b_octave_bands_match_iso_within_20_percent(seed, track, model):
    # Default 300 m profile: every octave of 0.011-2.82 cycles/m within 20 % of the ISO band integral.
    p = profile(seed=seed, coherence_model=model)
    bands = octave_periodogram(p, track)
    assert len(bands) == 8
    for lo, hi, var in bands:
        ratio = var / iso_band_variance(64e-6, lo, hi)
        assert 0.8 < ratio < 1.2, f"octave {lo:.3f}-{hi:.3f}: ratio {ratio:.3f}"


@pytest.mark.parametrize("model", ["independent", "isotropic"])
@pytest.mark.parametrize("track", [0, 1])
def test_long_profile_octave_bands_match_iso_within_5_percent(track, model):
    # 10x longer: finer frequency cells, negligible lead-in share; the construction converges.
    p = profile(length=3000.0, seed=7, coherence_model=model)
    for lo, hi, var in octave_periodogram(p, track):
        assert var / iso_band_variance(64e-6, lo, hi) == pytest.approx(1.0, abs=0.05)


def test_total_variance_is_the_band_integral():
    p = profile(length=3000.0, seed=7)
    s = np.linspace(0.0, 3000.0, 60000, endpoint=False)
    assert np.var(p.height(0, s)) == pytest.approx(iso_band_variance(64e-6, 0.011, 2.83), rel=0.02)


def test_class_c_has_four_times_the_psd_of_class_b():
    b, c = profile(road_class="B"), profile(road_class="C")
    for (lo, _, vb), (_, _, vc) in zip(octave_periodogram(b, 0), octave_periodogram(c, 0), strict=True):
        assert vc / vb == pytest.approx(4.0, rel=1e-9), lo
    s = np.linspace(0.0, 300.0, 3001)
    assert np.allclose(c.height(1, s), 2.0 * b.height(1, s), rtol=0, atol=1e-15)


def test_gd_n0_overrides_the_class():
    a = profile(road_class="A", gd_n0=256e-6)
    c = profile(road_class="C")
    s = np.linspace(0.0, 300.0, 1001)
    assert np.array_equal(a.height(0, s), c.height(0, s))


def test_zero_gd_n0_is_flat():
    p = profile(gd_n0=0.0)
    s = np.linspace(-5.0, 300.0, 2001)
    for track in (0, 1):
        assert not np.any(p.height(track, s))
        assert not np.any(p.slope(track, s))
    z, dz = p.corner_heights(150.0, WHEELBASE)
    assert not np.any(z) and not np.any(dz)


def test_rear_track_is_the_front_track_delayed_by_the_wheelbase():
    p = profile()
    for s in np.linspace(0.0, 300.0, 97):
        z, dz = p.corner_heights(float(s), WHEELBASE)
        zd, dzd = p.corner_heights(float(s) - WHEELBASE, 0.0)
        assert z[2:].tolist() == zd[:2].tolist()  # rl, rr now = fl, fr a wheelbase earlier
        assert dz[2:].tolist() == dzd[:2].tolist()


@settings(max_examples=200, deadline=None)
@given(st.floats(-3.0, 300.0), st.floats(0.0, 3.0))
def test_corner_heights_agree_with_height_and_slope(s_front, wheelbase):
    p = profile()
    z, dz = p.corner_heights(s_front, wheelbase)
    s = np.array([s_front, s_front, s_front - wheelbase, s_front - wheelbase])
    tracks = (0, 1, 0, 1)
    ref_z = [float(p.height(t, x)) for t, x in zip(tracks, s, strict=True)]
    ref_d = [float(p.slope(t, x)) for t, x in zip(tracks, s, strict=True)]
    assert np.allclose(z, ref_z, rtol=1e-13, atol=1e-17)
    assert np.allclose(dz, ref_d, rtol=1e-13, atol=1e-17)


def test_profile_is_the_sum_of_its_sinusoids_after_the_lead_in():
    # Independent evaluation of the construction: a direct cosine sum at off-grid points.
    p = profile()
    s = np.random.default_rng(0).uniform(p.spec.lead_in, 300.0, 200)
    for track in (0, 1):
        arg = 2 * np.pi * p.frequencies[None, :] * s[:, None] + p.phases[track][None, :]
        direct = (p.amplitudes * np.cos(arg)).sum(axis=1)
        ddirect = -(p.amplitudes * 2 * np.pi * p.frequencies * np.sin(arg)).sum(axis=1)
        sigma = math.sqrt(iso_band_variance(64e-6, 0.011, 2.83))
        assert np.max(np.abs(p.height(track, s) - direct)) < 1e-5 * sigma
        assert np.max(np.abs(p.slope(track, s) - ddirect)) < 1e-3 * np.std(ddirect)


def test_slope_is_the_derivative_of_height():
    p = profile(seed=4)
    s = np.random.default_rng(1).uniform(-1.0, 299.0, 300)
    h = 1e-6
    fd = (p.height(1, s + h) - p.height(1, s - h)) / (2 * h)
    assert np.allclose(p.slope(1, s), fd, rtol=0, atol=1e-7)


def test_slope_is_continuous_at_grid_nodes_and_at_the_start():
    p = profile()
    nodes = np.arange(1, 15000, 997) * p.grid_step
    eps = 1e-9
    for track in (0, 1):
        assert np.allclose(p.slope(track, nodes - eps), p.slope(track, nodes + eps), rtol=0, atol=1e-7)
        assert np.allclose(p.height(track, nodes - eps), p.height(track, nodes + eps), rtol=0, atol=1e-10)


def test_flat_start_and_smooth_lead_in():
    p = profile()
    s = np.linspace(-10.0, 0.0, 101)
    assert not np.any(p.height(0, s)) and not np.any(p.slope(1, s))
    # Quintic fade: z = O(s³) near the start, so a vehicle at s = 0 starts in equilibrium.
    for eps in (1e-3, 1e-2):
        assert abs(p.height(0, eps)) < 20 * (eps / p.spec.lead_in) ** 3 * 0.05
    # The fade never makes the road rougher than the road itself.
    lead = np.linspace(0.0, p.spec.lead_in, 2001)
    after = np.linspace(p.spec.lead_in, 300.0, 20001)
    for track in (0, 1):
        assert np.abs(p.height(track, lead)).max() <= np.abs(p.height(track, after)).max()
        assert np.abs(p.slope(track, lead)).max() <= 2 * np.abs(p.slope(track, after)).max()


def test_same_seed_is_bit_identical_and_different_seed_differs():
    s = np.linspace(0.0, 300.0, 5001)
    a, b = RoadProfile(RoadSpec(seed=11)), RoadProfile(RoadSpec(seed=11))
    c = RoadProfile(RoadSpec(seed=12))
    for track in (0, 1):
        assert np.array_equal(a.height(track, s), b.height(track, s))
        assert (
            a.corner_heights(77.7, WHEELBASE)[0].tobytes() == b.corner_heights(77.7, WHEELBASE)[0].tobytes()
        )
        assert np.corrcoef(a.height(track, s), c.height(track, s))[0, 1] < 0.9


def band_coherence(p: RoadProfile, lo: float, hi: float) -> float:
    m = 12000
    s = np.arange(m) * p.length / m
    xl, xr = np.fft.rfft(p.height(0, s)), np.fft.rfft(p.height(1, s))
    n = np.arange(xl.size) / p.length
    b = (n >= lo) & (n < hi)
    cross = np.abs(np.sum(xl[b] * np.conj(xr[b])))
    return cross / math.sqrt(np.sum(np.abs(xl[b]) ** 2) * np.sum(np.abs(xr[b]) ** 2))


def test_coherence_one_gives_identical_tracks():
    p = profile(coherence_model="constant", coherence=1.0)
    s = np.linspace(-2.0, 300.0, 5001)
    assert np.array_equal(p.height(0, s), p.height(1, s))


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_coherence_sets_the_band_coherence_of_the_tracks(rho):
    # Top three octaves (>= 100 components each), averaged over seeds: |γ| ≈ ρ.
    values = [
        band_coherence(profile(coherence_model="constant", coherence=rho, seed=seed), lo, 2 * lo)
        for seed in (1, 2, 3, 4)
        for lo in (0.352, 0.704, 1.408)
    ]
    assert np.mean(values) == pytest.approx(rho, abs=0.08)


def test_coherence_keeps_each_track_psd_and_the_left_track():
    base = profile(coherence_model="independent")
    for rho in (0.3, 0.8):
        p = profile(coherence_model="constant", coherence=rho)
        assert np.array_equal(p.amplitudes, base.amplitudes)
        # Same left track, only started at another point of its period.
        shift = 2 * np.pi * p.frequencies * (p.start_offset - base.start_offset)
        assert np.allclose(np.angle(np.exp(1j * (p.phases[0] - base.phases[0] - shift))), 0.0, atol=1e-9)
        for (_, _, v0), (_, _, v1) in zip(octave_periodogram(base, 1), octave_periodogram(p, 1), strict=True):
            assert v1 == pytest.approx(v0, rel=0.02)


TRACK = 1.33  # m, Table A3: T_f = T_r


@pytest.mark.parametrize("waviness", [1.5, 2.0, 2.5, 3.0])
def test_isotropic_coherence_is_the_bessel_closed_form(waviness):
    # Independent evaluation: scipy's K_nu against the module's quadrature of its integral form.
    from scipy.special import gamma, kv

    n = np.geomspace(1e-4, 3.0, 200)
    nu, x = waviness / 2, 2 * np.pi * n * TRACK
    expected = 2 ** (1 - nu) * x**nu * kv(nu, x) / gamma(nu)
    # gamma <= 1 = gamma(0): the absolute tolerance is relative to the coherence's scale
    assert np.allclose(isotropic_coherence(n, TRACK, waviness), expected, rtol=1e-7, atol=1e-9)


def test_isotropic_coherence_limits_and_monotone_fall():
    n = np.geomspace(1e-9, 50.0, 400)
    g = isotropic_coherence(n, TRACK)
    assert g[0] == pytest.approx(1.0, abs=1e-12)  # wavelengths >> track: one line
    assert np.all(np.diff(g) <= 1e-12) and g[-1] < 1e-100  # falls with n, to 0 for short waves
    # w = 1: K_1/2 is elementary, gamma = exp(-x)
    assert np.allclose(isotropic_coherence(n, TRACK, 1.0), np.exp(-2 * np.pi * n * TRACK), rtol=1e-9)
    # Only the product n*T matters: twice the track spacing halves the frequency scale.
    assert np.allclose(isotropic_coherence(n, 2 * TRACK), isotropic_coherence(2 * n, TRACK), rtol=1e-12)


def welch_band_coherence(p: RoadProfile, lo: float, hi: float, dx: float = 0.05, segment: float = 200.0):
    """Re(Pxy)/sqrt(Pxx Pyy) over [lo, hi) from Welch estimates (Hann, 50 % overlap) of the two tracks."""
    from scipy.signal import csd, welch

    s = np.arange(p.spec.lead_in + 1.0, p.length, dx)
    zl, zr = p.height(0, s), p.height(1, s)
    kw = {"fs": 1.0 / dx, "nperseg": int(segment / dx)}
    f, pxy = csd(zl, zr, **kw)
    _, pxx = welch(zl, **kw)
    _, pyy = welch(zr, **kw)
    b = (f >= lo) & (f < hi)
    return float(np.sum(pxy[b].real) / math.sqrt(np.sum(pxx[b]) * np.sum(pyy[b])))


def band_model(p: RoadProfile, lo: float, hi: float) -> tuple[float, float]:
    """Model coherence over [lo, hi) (variance-weighted) and the standard deviation of a single
    realisation's estimate: component k contributes A_k²·cos(beta_k·u_k) with u_k ~ U(-1, 1),
    E[cos] = gamma_k, E[cos²] = (1 + sinc(2 beta_k))/2."""
    k = (p.frequencies >= lo) & (p.frequencies < hi)
    a2 = p.amplitudes[k] ** 2
    g = isotropic_coherence(p.frequencies[k], p.spec.track_spacing, p.spec.waviness)
    beta = np.array([brentq_sinc(x) for x in g])
    var_cos = 0.5 * (1.0 + np.sinc(2.0 * beta / np.pi)) - g**2
    return float(np.sum(a2 * g) / a2.sum()), float(math.sqrt(np.sum(a2**2 * var_cos)) / a2.sum())


def brentq_sinc(gamma: float) -> float:
    from scipy.optimize import brentq

    if gamma >= 1.0:
        return 0.0
    if gamma <= 0.0:
        return math.pi
    return brentq(lambda b: math.sin(b) / b - gamma, 1e-12, math.pi)


@pytest.mark.parametrize("seed", [1, 2])
def test_welch_coherence_of_a_long_isotropic_road_matches_the_model(seed):
    # Low (25-50 m waves, gamma ~ 0.94), middle (6-12 m, ~ 0.64) and high (0.5-1 m, ~ 0) n.
    p = profile(length=3000.0, seed=seed, coherence_model="isotropic")
    estimates = []
    for lo, hi in [(0.02, 0.04), (0.08, 0.16), (1.0, 2.0)]:
        model, sigma = band_model(p, lo, hi)
        est = welch_band_coherence(p, lo, hi)
        assert abs(est - model) <= 4.0 * sigma, (
            f"{lo}-{hi} cycles/m: Welch {est:.4f}, model {model:.4f} ± {sigma:.4f}"
        )
        estimates.append(est)
    assert estimates[0] > 0.9 and estimates[0] > estimates[1] + 0.2 > estimates[2] + 0.4  # falls with n


def test_the_coherence_models_differ_only_in_the_right_tracks_phases():
    def drawn_left_phases(p: RoadProfile) -> np.ndarray:  # before the shift to the start point
        return p.phases[0] - 2 * np.pi * p.frequencies * p.start_offset

    left = [drawn_left_phases(profile(coherence_model=m)) for m in COHERENCE_MODELS]
    for other in left[1:]:
        assert np.allclose(np.angle(np.exp(1j * (other - left[0]))), 0.0, atol=1e-9)
    # The old default (independent tracks) is still drawn bit for bit: independent == constant 0.
    a, b = profile(coherence_model="independent"), profile(coherence_model="constant", coherence=0.0)
    s = np.linspace(0.0, 300.0, 3001)
    assert np.array_equal(a.height(1, s), b.height(1, s))
    # The isotropic road has little cross-slope at long wavelengths: (zL - zR) far below independent.
    iso = profile(coherence_model="isotropic")
    cross = [np.std(r.height(0, s) - r.height(1, s)) for r in (iso, a)]
    assert cross[0] < 0.5 * cross[1]


def test_the_road_starts_near_the_mean_of_both_tracks():
    # The fade-in acts on heights near zero: the start is one of the quietest points of the period.
    p = profile()
    s = np.linspace(p.spec.lead_in, 300.0, 30001)
    raw = [float(np.sum(p.amplitudes * np.cos(p.phases[t]))) for t in (0, 1)]  # undamped sum at s = 0
    level = np.hypot(p.height(0, s), p.height(1, s))
    assert math.hypot(*raw) <= np.quantile(level, 0.01)


def test_beyond_the_end_raises_naming_s_and_length():
    p = profile()
    with pytest.raises(ValueError, match=r"300\.5.*300"):
        p.corner_heights(300.5, WHEELBASE)
    with pytest.raises(ValueError, match="length"):
        p.height(0, [1.0, 301.0])
    with pytest.raises(FloatingPointError, match="non-finite"):  # a diverged state, not the road's end
        p.corner_heights(float("nan"), WHEELBASE)
    with pytest.raises(ValueError, match="wheelbase"):
        p.corner_heights(10.0, float("nan"))
    with pytest.raises(ValueError, match="finite"):
        p.slope(1, [np.nan])
    with pytest.raises(ValueError, match="track"):
        p.height(2, 1.0)
    assert p.corner_heights(300.0, WHEELBASE)[0].shape == (4,)  # the end itself is on the road


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"road_class": "Z"}, "road_class"),
        ({"gd_n0": -1e-6}, "gd_n0"),
        ({"n0": float("nan")}, "n0"),
        ({"length": -10.0}, "length"),
        ({"length": 50.0}, "length"),  # shorter than the longest wave 1/n_min
        ({"n_min": 3.0}, "n_max"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"coherence": 1.5}, "coherence"),
        ({"coherence_model": "kamash"}, "coherence_model"),
        ({"track_spacing": 0.0}, "track_spacing"),
        ({"lead_in": 0.0}, "lead_in"),
        ({"lead_in": 400.0}, "lead_in"),
        ({"grid_step": 0.1}, "grid_step"),
        ({"waviness": float("inf")}, "waviness"),
    ],
)
def test_bad_spec_raises_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        RoadSpec(**kw)


def test_unknown_keywords_raise():
    with pytest.raises(TypeError):
        RoadSpec(roughness=1.0)
    with pytest.raises(TypeError):
        RoadProfile(RoadSpec(), seed=3)


@pytest.mark.parametrize(
    "spec",
    [
        RoadSpec(),
        RoadSpec(road_class="D", seed=9, coherence_model="constant", coherence=0.25),
        RoadSpec(coherence_model="independent", track_spacing=1.5),
        RoadSpec(gd_n0=1e-5, length=500.0, lead_in=5.0),
    ],
)
def test_road_parameters_round_trip(spec):
    d = road_to_parameters(spec)
    assert all(isinstance(v, int | float) for v in d.values())
    assert road_from_parameters(d) == spec
    with pytest.raises(ValueError, match="unknown"):
        road_from_parameters({**d, "road_colour": 1.0})
    with pytest.raises(ValueError, match="missing"):
        road_from_parameters({k: v for k, v in d.items() if k != "road_seed"})
    with pytest.raises(ValueError, match="road_class"):
        road_from_parameters({**d, "road_class": 8})
