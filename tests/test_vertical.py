"""The shared vertical model: signs, matrices generated from the force functions, decomposition."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fmus.models.vertical import (
    COORDINATES,
    CORNERS,
    DISTURBANCES,
    INPUTS,
    OUTPUTS,
    STATES,
    VerticalParams,
    contact_force,
    generalised_forces,
    linear_model,
    static_loads,
    tyre_force,
    vertical_matrices,
)

P = VerticalParams()
LM = linear_model(P)
MATS = vertical_matrices(P)
Z4 = np.zeros(4)
finite = st.floats(-1.0, 1.0, allow_nan=False)


def freqs_hz(A):
    ev = np.linalg.eigvals(A)
    return np.sort(np.abs(ev[ev.imag > 0].imag)) / (2 * np.pi)


def test_names_and_shapes():
    assert CORNERS == ("fl", "fr", "rl", "rr")
    assert len(STATES) == 22 and len(COORDINATES) == 11
    assert STATES[:4] == ("vzs_fl", "zs_fl", "vzr_fl", "zr_fl")
    assert STATES[16:] == ("vzc", "zc", "pitch_rate", "pitch", "roll_rate", "roll")
    assert LM.A.shape == (22, 22) and LM.B.shape == (22, 4) and LM.B_w.shape == (22, len(DISTURBANCES))
    assert LM.C.shape == (len(OUTPUTS), 22) and LM.D.shape == (15, len(INPUTS))


def test_table_a3_values_and_validation():
    assert P.m_c == 720 and P.I_x == 319 and P.I_y == 1192 and P.I_z == 1000
    assert list(P.k_s) == [15e3, 15e3, 17e3, 17e3] and list(P.c_s) == [1e3] * 4
    assert P.k_r[0] == 4e6 and P.k_t[0] == 200e3 and P.m_s[0] == 22.5 and P.m_r[0] == 17
    assert (P.a, P.b, P.h_pc, P.h_rc, P.h_c, P.T_f, P.T_r) == (0.795, 0.975, 0.105, 0.235, 0.495, 1.33, 1.33)
    with pytest.raises(ValueError):
        VerticalParams(m_c=-1.0)
    with pytest.raises(ValueError):
        VerticalParams(k_s=(1.0, 2.0, 3.0))
    with pytest.raises(TypeError):
        VerticalParams(bogus=1.0)
    with pytest.raises(ValueError):
        P.k_s[0] = 1.0  # read-only arrays: the frozen dataclass really is frozen


def test_static_loads_balance_weight_and_moment():
    s = static_loads(P)
    assert np.sum(s.tyre) == pytest.approx(P.m_total * P.g, rel=1e-12)
    assert np.sum(s.suspension) == pytest.approx(P.m_c * P.g, rel=1e-12)
    # moments of the sprung weight's supports about the CG vanish
    assert P.lever_theta @ s.suspension == pytest.approx(0.0, abs=1e-9)
    # docs/design.md §11: static bearing load about 2.2 kN front, 1.8 kN rear
    assert s.bearing[0] == pytest.approx(2.2e3, rel=0.03) and s.bearing[2] == pytest.approx(1.8e3, rel=0.03)


def test_signs_follow_the_conventions():
    """Each input alone, with the physically expected direction of every response."""

    def acc(**kw):
        args = dict(q=np.zeros(11), qd=np.zeros(11), f_act=Z4, z_g=Z4, f_uef=Z4, a_xy=(0.0, 0.0))
        args.update(kw)
        return generalised_forces(
            args["q"], args["qd"], args["f_act"], args["z_g"], args["f_uef"], args["a_xy"], P
        )

    q = acc(f_act=np.array([100.0, 0, 0, 0]))  # fl actuator: body up, nose up, left up; stator down
    assert q[0] > 0 and q[1] < 0 and q[2] > 0 and q[3] < 0 and np.all(q[4:] == 0)
    q = acc(f_act=np.array([0, 0, 0, 100.0]))  # rr: body up, nose down, right up (phi < 0)
    assert q[0] > 0 and q[1] > 0 and q[2] < 0 and q[6] < 0
    q = acc(f_uef=np.array([0, 50.0, 0, 0]))  # UEF pushes the fr stator up, the rotor down
    assert q[4] == 50.0 and q[8] == -50.0 and np.all(q[:3] == 0)
    q = acc(z_g=np.array([0.01, 0, 0, 0]))  # a bump lifts the fl rotor
    assert q[7] == pytest.approx(P.k_t[0] * 0.01)
    q = acc(a_xy=(1.0, 0.0))  # forward acceleration: nose up
    assert q[1] < 0 and q[0] == 0 and q[2] == 0
    q = acc(a_xy=(0.0, 1.0))  # left turn: body rolls right = left side up
    assert q[2] > 0
    th = np.zeros(11)
    th[1] = 0.01  # nose down: front springs compressed push the body back
    q = acc(q=th)
    assert q[1] < 0


def test_recombined_subsystems_reproduce_the_full_model():
    A = np.zeros((22, 22))
    B = np.zeros((22, 4))
    Bw = np.zeros((22, 10))
    C = np.zeros((15, 22))
    D = np.zeros((15, 4))
    Ew = np.zeros((15, 10))
    x5, y5 = LM.body_states, LM.body_outputs
    w5 = list(LM.body_disturbances)
    for i in range(4):
        xi, yi, wi = LM.corner_states(i), LM.corner_outputs(i), LM.corner_disturbances(i)
        A[xi, xi] = LM.A_i[i]
        A[xi, x5] = LM.A_i5[i]
        A[x5, xi] = LM.A_5i[i]
        B[xi, i] = LM.B_i[i][:, 0]
        B[x5, i] = LM.B_5i[i][:, 0]
        Bw[xi, wi[0]], Bw[xi, wi[1]] = LM.B_wi[i][:, 0], LM.B_wi[i][:, 1]
        C[yi, xi], C[yi, x5] = LM.C_i[i], LM.C_i5[i]
        C[y5, xi] = LM.C_5i[i]
        D[yi, i], D[y5, i] = LM.D_i[i][:, 0], LM.D_5i[i][:, 0]
        Ew[yi, wi[0]], Ew[yi, wi[1]] = LM.E_wi[i][:, 0], LM.E_wi[i][:, 1]
    A[x5, x5] = LM.A_5
    Bw[x5, w5[0]], Bw[x5, w5[1]] = LM.B_w5[:, 0], LM.B_w5[:, 1]
    C[y5, x5] = LM.C_5
    Ew[y5, w5[0]], Ew[y5, w5[1]] = LM.E_w5[:, 0], LM.E_w5[:, 1]
    # recombination is exact: nothing outside the blocks (corners couple only through the body)
    for full, rec in ((LM.A, A), (LM.B, B), (LM.B_w, Bw), (LM.C, C), (LM.D, D), (LM.E_w, Ew)):
        np.testing.assert_array_equal(full, rec)
    # a corner's input acts on its own corner and the body only
    assert np.count_nonzero(LM.B[:16]) == 4


def test_appendix_b_entries():
    """Entries of A_511, A_522, A_i5, A_5i, B_5i, B_w5 typed from Appendix B, signs derived."""
    k, c, a, b, T = P.k_s, P.c_s, P.a, P.b, P.T_f
    mc, Iy, Ix, g = P.m_c, P.I_y, P.I_x, P.g
    A511 = np.array(
        [
            [
                -c.sum() / mc,
                -k.sum() / mc,
                (a * c[:2].sum() - b * c[2:].sum()) / mc,
                (a * k[:2].sum() - b * k[2:].sum()) / mc,
            ],
            [1, 0, 0, 0],
            [
                (a * c[:2].sum() - b * c[2:].sum()) / Iy,
                (a * k[:2].sum() - b * k[2:].sum()) / Iy,
                -(a**2 * c[:2].sum() + b**2 * c[2:].sum()) / Iy,
                (mc * g * P.h_pc - (a**2 * k[:2].sum() + b**2 * k[2:].sum())) / Iy,
            ],
            [0, 0, 1, 0],
        ]
    )
    A522 = np.array([[-(T**2) * c.sum() / (4 * Ix), (mc * g * P.h_rc - T**2 * k.sum() / 4) / Ix], [1, 0]])
    np.testing.assert_allclose(LM.A_5[:4, :4], A511, rtol=1e-12)
    np.testing.assert_allclose(LM.A_5[4:, 4:], A522, rtol=1e-12)
    np.testing.assert_allclose(LM.A_5[:4, 4:], 0.0, atol=1e-12)  # A_5 = diag(A_511, A_522) (T_f = T_r)
    np.testing.assert_allclose(LM.A_5[4:, :4], 0.0, atol=1e-12)
    lever = [-a, -a, b, b]
    side = [1, -1, 1, -1]  # (-1)^(i-1)
    for i in range(4):
        ms = P.m_s[i]
        row = [c[i] / ms, k[i] / ms, lever[i] * c[i] / ms, lever[i] * k[i] / ms]
        row += [side[i] * T * c[i] / (2 * ms), side[i] * T * k[i] / (2 * ms)]
        np.testing.assert_allclose(LM.A_i5[i][0], row, rtol=1e-12)  # stator acceleration row
        np.testing.assert_array_equal(LM.A_i5[i][1:], 0.0)
        np.testing.assert_allclose(LM.A_5i[i][0], [c[i] / mc, k[i] / mc, 0, 0], rtol=1e-12)
        np.testing.assert_allclose(
            LM.A_5i[i][2], [lever[i] * c[i] / Iy, lever[i] * k[i] / Iy, 0, 0], rtol=1e-12
        )
        np.testing.assert_allclose(
            LM.A_5i[i][4], [side[i] * c[i] * T / (2 * Ix), side[i] * k[i] * T / (2 * Ix), 0, 0]
        )
        np.testing.assert_allclose(LM.B_5i[i][:, 0], [1 / mc, 0, lever[i] / Iy, 0, side[i] * T / (2 * Ix), 0])
    Bw5 = np.zeros((6, 2))
    Bw5[2, 0] = -mc * P.h_pc / Iy
    Bw5[4, 1] = mc * P.h_rc / Ix
    np.testing.assert_allclose(LM.B_w5, Bw5, rtol=1e-12)


def test_corner_subsystem_closed_form():
    i = 1
    ks, cs, kr, kt, ms, mr = P.k_s[i], P.c_s[i], P.k_r[i], P.k_t[i], P.m_s[i], P.m_r[i]
    Ai = np.array(
        [
            [-cs / ms, -(ks + kr) / ms, 0, kr / ms],
            [1, 0, 0, 0],
            [0, kr / mr, 0, -(kr + kt) / mr],
            [0, 0, 1, 0],
        ]
    )
    np.testing.assert_allclose(LM.A_i[i], Ai, rtol=1e-12)
    np.testing.assert_allclose(LM.B_i[i][:, 0], [-1 / ms, 0, 0, 0])
    np.testing.assert_allclose(LM.B_wi[i], [[0, 1 / ms], [0, 0], [kt / mr, -1 / mr], [0, 0]])
    np.testing.assert_allclose(LM.E_wi[i], [[0, 0], [0, 0], [-1, 0]])


def test_matrices_are_reciprocal_and_stable():
    np.testing.assert_allclose(MATS.K, MATS.K.T, atol=1e-9)
    np.testing.assert_allclose(MATS.C, MATS.C.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(MATS.K) > 0)  # gravity terms do not destabilise Table A3's car
    assert np.all(np.linalg.eigvalsh(MATS.C) > -1e-9)
    assert np.all(np.linalg.eigvals(LM.A).real < 0)


@settings(max_examples=40, deadline=None)
@given(arrays(float, 11, elements=finite), arrays(float, 4, elements=finite))
def test_potential_energy_matches_an_independent_expression(q, zg):
    """1/2 q'Kq - zg-coupling equals the spring and gravity energies written out by hand."""
    zc, th, ph, zs, zr = q[0], q[1], q[2], q[3:7], q[7:11]
    lev_th = np.array([-P.a, -P.a, P.b, P.b])
    lev_ph = np.array([P.T_f, -P.T_f, P.T_r, -P.T_r]) / 2
    zb = zc + lev_th * th + lev_ph * ph
    V = 0.5 * np.sum(P.k_s * (zs - zb) ** 2 + P.k_r * (zs - zr) ** 2 + P.k_t * (zr - zg) ** 2)
    V -= 0.5 * P.m_c * P.g * (P.h_pc * th**2 + P.h_rc * ph**2)  # CG above the axes
    V_mat = 0.5 * q @ MATS.K @ q - q @ MATS.B_zg @ zg + 0.5 * np.sum(P.k_t * zg**2)
    assert V_mat == pytest.approx(V, rel=1e-9, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    arrays(float, 11, elements=finite),
    arrays(float, 11, elements=finite),
    arrays(float, 4, elements=finite),
    arrays(float, 4, elements=finite),
    arrays(float, 4, elements=finite),
    arrays(float, 2, elements=finite),
)
def test_matrices_reproduce_the_force_functions(q, qd, fa, zg, fu, axy):
    direct = generalised_forces(q, qd, 1e3 * fa, 0.01 * zg, 1e3 * fu, axy, P)
    mat = -MATS.K @ q - MATS.C @ qd + MATS.B_act @ (1e3 * fa) + MATS.B_zg @ (0.01 * zg)
    mat += MATS.B_uef @ (1e3 * fu) + MATS.B_a @ axy
    np.testing.assert_allclose(mat, direct, rtol=1e-9, atol=1e-6)


@settings(max_examples=30, deadline=None)
@given(
    arrays(float, 22, elements=finite), arrays(float, 4, elements=finite), arrays(float, 10, elements=finite)
)
def test_output_matrices(x, u, w):
    u = 500 * u
    y = LM.C @ x + LM.D @ u + LM.E_w @ w
    pos = {n: x[STATES.index(n)] for n in STATES}
    lev_th, lev_ph = P.lever_theta, P.lever_phi
    for i, c in enumerate(CORNERS):
        zb = pos["zc"] + lev_th[i] * pos["pitch"] + lev_ph[i] * pos["roll"]
        assert y[3 * i] == pytest.approx(zb - pos[f"zs_{c}"], abs=1e-12)
        assert y[3 * i + 1] == pytest.approx(pos[f"zs_{c}"] - pos[f"zr_{c}"], abs=1e-12)
        assert y[3 * i + 2] == pytest.approx(pos[f"zr_{c}"] - w[i], abs=1e-12)
    xdot = LM.A @ x + LM.B @ u + LM.B_w @ w
    assert y[12] == pytest.approx(xdot[16], rel=1e-12, abs=1e-9)  # z_c'' is the vz_c derivative
    assert (y[13], y[14]) == (x[19], x[21])


def test_eigenfrequencies_against_closed_forms():
    assert 100 < freqs_hz(LM.A)[-1] < 106  # docs/design.md §5: ~103 Hz with the dampers
    f = freqs_hz(linear_model(replace(P, c_s=0.0)).A)  # undamped: natural frequencies
    assert len(f) == 11
    m_eff = P.m_s[0] * P.m_r[0] / (P.m_s[0] + P.m_r[0])
    f_sr = np.sqrt(P.k_r[0] / m_eff) / (2 * np.pi)  # stator against rotor, ~102 Hz
    np.testing.assert_allclose(f[-4:], f_sr, rtol=0.02)
    # wheel hop: unsprung mass between spring and tyre (body still), front and rear
    hop = np.sqrt((P.k_s + P.k_t) / P.m_unsprung) / (2 * np.pi)
    np.testing.assert_allclose(np.sort(f[3:7]), np.sort(hop), rtol=0.03)
    # body: springs, bearings and tyres in series
    k_eq = 1.0 / (1.0 / P.k_s + 1.0 / P.k_r + 1.0 / P.k_t)
    bounce = np.sqrt(k_eq.sum() / P.m_c) / (2 * np.pi)
    k_roll = np.sum(k_eq * P.lever_phi**2) - P.m_c * P.g * P.h_rc
    roll = np.sqrt(k_roll / P.I_x) / (2 * np.pi)
    k_pitch = np.sum(k_eq * P.lever_theta**2) - P.m_c * P.g * P.h_pc
    pitch = np.sqrt(k_pitch / P.I_y) / (2 * np.pi)
    # bounce and pitch couple (a != b): compare the pair; roll is decoupled
    np.testing.assert_allclose(sorted(f[:3]), sorted([pitch, bounce, roll]), rtol=0.06)
    assert all(0.9 < x < 1.5 for x in f[:3])


def test_static_roll_under_lateral_acceleration_closed_form():
    """Steady a_y: phi = m_c h_rc a_y / (k_phi - m_c g h_rc), spring, bearing, tyre in series."""
    w = np.zeros(10)
    w[9] = 1.0
    x = np.linalg.solve(LM.A, -LM.B_w @ w)
    k_eq = 1.0 / (1.0 / P.k_s + 1.0 / P.k_r + 1.0 / P.k_t)
    k_phi = np.sum(k_eq * P.lever_phi**2)
    expected = P.m_c * P.h_rc / (k_phi - P.m_c * P.g * P.h_rc)
    assert x[STATES.index("roll")] == pytest.approx(expected, rel=1e-9)
    assert x[STATES.index("zc")] == pytest.approx(0.0, abs=1e-12)


def test_uef_stiffness_softens_the_stator_rotor_mode():
    k_e = 2.25e6
    f0 = freqs_hz(LM.A)[-1]
    A = LM.A + LM.B_w[:, 4:8] @ (k_e * LM.C[[1, 4, 7, 10]])  # f_uef = k_e * ecc
    f1 = freqs_hz(A)[-1]
    soft = freqs_hz(linear_model(replace(P, k_r=P.k_r - k_e)).A)[-1]
    assert f1 == pytest.approx(soft, rel=1e-9)
    assert 60 < f1 < 80 and f1 / f0 == pytest.approx(np.sqrt((P.k_r[0] - k_e) / P.k_r[0]), rel=0.05)


def test_unilateral_tyre_and_contact():
    s = static_loads(P).tyre
    zr = np.array([0.0, 0.02, 0.5, -0.01])
    f = tyre_force(zr, Z4, P, s)
    assert np.all(f >= -s) and f[2] == -s[2] and f[3] == pytest.approx(P.k_t[3] * 0.01)
    np.testing.assert_array_equal(tyre_force(zr, Z4, P), -P.k_t * zr)
    ecc = np.array([0.0, 0.7e-3, 0.9e-3, -1.0e-3])
    fc, on = contact_force(ecc, Z4, 0.8e-3, 1e8, 0.0)
    assert list(on) == [False, False, True, True]
    assert (
        fc[0] == fc[1] == 0.0
        and fc[2] == pytest.approx(-1e8 * 0.1e-3)
        and fc[3] == pytest.approx(1e8 * 0.2e-3)
    )
    # leaving fast: the damper may cancel the spring, but never pulls
    fc, _ = contact_force(ecc, np.array([0, 0, -10.0, 10.0]), 0.8e-3, 1e8, 1e5)
    assert fc[2] <= 0 and fc[3] >= 0
    fc, _ = contact_force(ecc, np.array([0, 0, 1.0, -1.0]), 0.8e-3, 1e8, 1e5)
    assert fc[2] == pytest.approx(-(1e8 * 0.1e-3 + 1e5)) and fc[3] == pytest.approx(1e8 * 0.2e-3 + 1e5)


@pytest.mark.parametrize("a_x, a_y", [(0.0, 4.0), (-3.0, 0.0), (1.5, -2.0)])
def test_steady_load_transfer_balances_the_overturning_moments(a_x, a_y):
    """Steady acceleration with the ground forces that cause it: springs (via the body) plus links
    carry the whole moment; the outside of the turn and the front under braking gain load."""
    m, L = P.m_total, P.wheelbase
    w = np.zeros(10)
    w[8:10] = a_x, a_y
    fg = np.array([m * a_x, m * a_y * P.b / L, m * a_y * P.a / L])  # axle shares of m a_y
    x = np.linalg.solve(LM.A, -(LM.B_w @ w + LM.B_ground @ fg))
    zr = np.array([x[STATES.index(f"zr_{c}")] for c in CORNERS])
    ft = -P.k_t * zr  # dynamic tyre loads (flat road)
    th, ph = x[STATES.index("pitch")], x[STATES.index("roll")]
    assert ft.sum() == pytest.approx(0.0, abs=1e-6)  # transfer only
    h_ra, h_pa = P.h_c - P.h_rc, P.h_c - P.h_pc
    roll_moment = P.m_c * P.h_rc * (a_y + P.g * ph) + m * a_y * h_ra
    pitch_moment = P.m_c * P.h_pc * (a_x - P.g * th) + m * a_x * h_pa
    assert P.lever_phi @ ft == pytest.approx(-roll_moment, rel=1e-9, abs=1e-6)
    assert P.lever_theta @ ft == pytest.approx(pitch_moment, rel=1e-9, abs=1e-6)
    if a_y > 0:
        assert ft[1] > 0 > ft[0] and ft[3] > 0 > ft[2] and ph > 0
    if a_x < 0:
        assert ft[0] > 0 > ft[2] and th > 0  # braking: nose dives, front loaded
    # the links' share: the lateral ground force at the roll-axis height, on the stators only
    f_link = LM.B_ground[[0, 4, 8, 12]] @ fg * P.m_s
    assert P.lever_phi @ f_link == pytest.approx(m * a_y * h_ra, rel=1e-9, abs=1e-9)
    assert np.count_nonzero(LM.B_ground[16:]) == 0
