"""The 18-DOF vehicle's compiled kernels: state layout, right-hand side, RK4 integrator, outputs.

The physics of :mod:`fmus.models.vehicle` (its docstring and docs/model.md) as numba kernels
(:mod:`fmus.models.jit`) on flat arrays: :func:`_rhs` is dx/dt, :func:`_advance` integrates a macro
step in RK4 sub-steps with the UEF law evaluated at every stage, :func:`_outputs` writes every
reported signal. The :class:`~fmus.models.vehicle.Vehicle` packs its parameters into the vectors
and matrices the kernels take (the ``_C_*`` and ``_M_*`` indices) and turns their status codes into
exceptions.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel
from .road import corner_road
from .scenario import interp1
from .tyre import mf_forces, rolling_moment, slip_rates
from .vertical import COORDINATES, CORNERS, STATES, contact_1, corner_height

__all__ = ["MAX_BODY_ANGLE", "MAX_SUSPENSION_DEFLECTION", "OUTPUT_NAMES", "STATE_NAMES"]

# Where the model stops being a model: beyond these the vehicle fails instead of reporting garbage.
MAX_BODY_ANGLE = 0.5  # rad (29°): roll/pitch kinematics are linearised
MAX_SUSPENSION_DEFLECTION = 0.5  # m: linear suspension springs, no bump stops modelled

# -- state layout ---------------------------------------------------------------------------------
# positions q = [z_s(4), z_r(4), z_c, theta, phi], rates in the same order, then the rest
_ZS, _ZR = slice(0, 4), slice(4, 8)
_ZC, _TH, _PH = 8, 9, 10
_Q, _V = slice(0, 11), slice(11, 22)
_VZS, _VZR = slice(11, 15), slice(15, 19)
_VZC, _DTH, _DPH = 19, 20, 21
_OM, _KAP, _ALP = slice(22, 26), slice(26, 30), slice(30, 34)
_OM0, _KAP0, _ALP0 = 22, 26, 30
_VX, _VY, _R, _S, _PSI, _X, _Y = 34, 35, 36, 37, 38, 39, 40
_N = 41
_SCALARS = slice(34, 41)
STATE_NAMES = (
    tuple(f"zs_{c}" for c in CORNERS)
    + tuple(f"zr_{c}" for c in CORNERS)
    + ("zc", "pitch", "roll")
    + tuple(f"vzs_{c}" for c in CORNERS)
    + tuple(f"vzr_{c}" for c in CORNERS)
    + ("vzc", "pitch_rate", "roll_rate")
    + tuple(f"omega_{c}" for c in CORNERS)
    + tuple(f"kappa_{c}" for c in CORNERS)
    + tuple(f"alpha_{c}" for c in CORNERS)
    + ("vx", "vy", "yaw_rate", "distance", "yaw", "x", "y")
)
# this layout's vertical coordinates, as indices into vertical.COORDINATES
_PERM = np.array([COORDINATES.index({"pitch": "theta", "roll": "phi"}.get(n, n)) for n in STATE_NAMES[:11]])
# the DMPC state order (vertical.STATES) as indices into this layout
_DMPC_INDEX = np.array([STATE_NAMES.index(n) for n in STATES])


@kernel
def _rcf(phi, phi_dd, a_y, z_c, g, track_sum, h_rc, h_c, i_x, m_c):
    r_max = g * track_sum / 4.0
    overturn = abs(g * h_rc * phi + (h_c + z_c) * a_y + i_x / m_c * phi_dd)
    den = 0.5 * (r_max - overturn) / r_max + 0.5
    if den < 1e-6:  # finite even far past rollover
        den = 1e-6
    return 1.0 / den - 1.0


# -- the compiled right-hand side -------------------------------------------------------------------
# Scalars of the kernels, one float vector (index names below); per-corner rows in a (6, 4) matrix.
(_C_R, _C_IW, _C_DRAG, _C_M, _C_MC, _C_IZ, _C_HRC, _C_HPC, _C_CX, _C_CY, _C_IY, _C_IX, _C_DTH, _C_DPH,
 _C_XA, _C_XB, _C_YA, _C_YB, _C_GAP, _C_KC, _C_CC, _C_INVH, _C_LAST, _C_LENGTH, _C_WB, _C_G, _C_TRACKS,
 _C_HC, _N_C) = range(29)  # fmt: skip
_M_F0, _M_KT, _M_XI, _M_YI, _M_LTH, _M_LPH = range(6)
# diagnostics of one right-hand side (``store``): offsets in the diag vector
_D_ZG, _D_FT, _D_FZ, _D_FX, _D_FY, _D_ACC = 0, 4, 8, 12, 16, 20
_D_AXCG, _D_AYCG, _D_AX, _D_AY, _D_FG, _D_FSR, _D_DELTA, _N_D = 31, 32, 33, 34, 35, 38, 42, 43
# status codes of the kernels (the Python callers raise the errors)
_OK, _BEYOND_ROAD, _DIVERGED, _TYRE_INPUT, _NOT_FINITE, _BAD_INPUT, _OUT_OF_RANGE = 0, 1, 2, 3, 4, 5, 6

#: The flat output vector of :meth:`Vehicle.outputs_into`, in the FMU's variable names.
_CORNER_OUTPUTS = ("ecc", "omega", "susp_defl", "tire_load", "contact", "zs", "vzs", "zr", "vzr", "zg")
_SCALAR_OUTPUTS = (
    "v_ref", "vx", "vy", "az", "ax", "ay", "roll", "pitch", "roll_rate", "pitch_rate", "yaw_rate",
    "sideslip", "rcf", "zc", "vzc", "steer", "distance",
)  # fmt: skip
OUTPUT_NAMES = tuple(f"{b}_{c}" for b in _CORNER_OUTPUTS for c in CORNERS) + _SCALAR_OUTPUTS
_O_SCALAR = 4 * len(_CORNER_OUTPUTS)
_O_VREF = _O_SCALAR


@kernel
def _rhs(x, torque, f_act, f_uef, delta, cv, cm, tk, mp, mc_, mv, road, d, u, diag):
    """dx/dt of the 18-DOF vehicle into ``d`` (41,) at state ``x`` with the inputs held: torque
    (N m), f_act (N), the UEF on the stators f_uef (N), the front-wheel steer delta (rad).

    cv, cm: the scalars and per-corner rows of :class:`Vehicle` (``_C_*``, ``_M_*``); tk: the
    tyre's :attr:`MagicFormula.constants`; mp, mc_, mv: the vertical accelerations per state and
    per force, ``[aqv | bf]`` (11 x 37) as a sparse matrix (row pointers, columns, values: the
    zeros are skipped); road: the road's Hermite table; u: (15,) work vector; ``diag`` gets the intermediate
    signals (``_D_*``). Returns a status code (``_OK``, ``_BEYOND_ROAD``, ``_DIVERGED``, ``_TYRE_INPUT``).
    """
    vx, vy, r, s, psi = x[_VX], x[_VY], x[_R], x[_S], x[_PSI]
    th, ph, dth, dph = x[_TH], x[_PH], x[_DTH], x[_DPH]
    if not s <= cv[_C_LENGTH]:
        diag[_D_ZG] = s  # for the message
        return _DIVERGED if math.isnan(s) else _BEYOND_ROAD
    zg = diag[_D_ZG : _D_ZG + 4]
    dzg = diag[_D_FT : _D_FT + 4]  # slopes are not needed: scratch, overwritten below
    corner_road(road, cv[_C_INVH], int(cv[_C_LAST]), s, cv[_C_WB], zg, dzg)

    # vertical forces: UEF (with the master's coupling law), contact, unilateral tyre
    gap = cv[_C_GAP]
    for i in range(4):
        f = f_uef[i]
        fc, engaged = contact_1(x[i] - x[4 + i], x[11 + i] - x[15 + i], gap, cv[_C_KC], cv[_C_CC])
        if engaged:
            f = f + fc
        u[4 + i] = f
        ft = cm[_M_KT, i] * (zg[i] - x[4 + i])
        if ft < -cm[_M_F0, i]:
            ft = -cm[_M_F0, i]
        u[8 + i] = ft
        u[i] = f_act[i]

    # tyres in the wheel frames, forces in the vehicle frame
    if delta != 0.0:
        c_f, s_f = math.cos(delta), math.sin(delta)
    else:
        c_f, s_f = 1.0, 0.0
    f_x_sum = f_yf = f_yr = 0.0
    fxl0 = fxl1 = fxl2 = fxl3 = 0.0
    radius, iw = cv[_C_R], cv[_C_IW]
    for i in range(4):
        vxw = vx - r * cm[_M_YI, i]  # hub velocity in the vehicle frame
        vyw = vy + r * cm[_M_XI, i]
        c, sn = (c_f, s_f) if i < 2 else (1.0, 0.0)
        if delta != 0.0:  # into the wheel frame
            vxw, vyw = c * vxw + sn * vyw, c * vyw - sn * vxw
        kap, alp, om = x[_KAP0 + i], x[_ALP0 + i], x[_OM0 + i]
        dk, da = slip_rates(kap, alp, vxw, vyw, om, radius, tk)
        fz = cm[_M_F0, i] + u[8 + i]
        fx, fy, ok = mf_forces(kap, alp, fz, tk)
        if not ok:
            return _TYRE_INPUT
        if delta != 0.0:  # forces back into the vehicle frame
            fxb, fyb = c * fx - sn * fy, sn * fx + c * fy
        else:
            fxb, fyb = fx, fy
        if i == 0:
            fxl0 = fxb
        elif i == 1:
            fxl1 = fxb
        elif i == 2:
            fxl2 = fxb
        else:
            fxl3 = fxb
        if i < 2:
            f_yf += fyb
        else:
            f_yr += fyb
        m_rr = rolling_moment(fz, om, radius, tk)
        d[_OM0 + i] = (torque[i] - fx * radius - m_rr) / iw
        d[_KAP0 + i] = dk
        d[_ALP0 + i] = da
        diag[_D_FZ + i] = fz
        diag[_D_FX + i] = fx
        diag[_D_FY + i] = fy
    f_x_sum = fxl0 + fxl1 + fxl2 + fxl3
    mz = cv[_C_XA] * f_yf + cv[_C_XB] * f_yr - cv[_C_YA] * (fxl0 - fxl1) - cv[_C_YB] * (fxl2 - fxl3)
    f_air = cv[_C_DRAG] * vx * abs(vx)

    # vertical accelerations (without the a_x, a_y terms)
    u[12], u[13], u[14] = f_x_sum, f_yf, f_yr
    for i in range(11):
        a = 0.0
        b = 0.0
        for q in range(mp[i], mp[i + 1]):
            j = mc_[q]
            if j < 22:
                a += mv[q] * x[j]
            else:
                b += mv[q] * u[j - 22]
        d[11 + i] = a + b

    # planar motion with the pitch/roll coupling solved in closed form
    m, mc, h_rc, h_pc = cv[_C_M], cv[_C_MC], cv[_C_HRC], cv[_C_HPC]
    cx, cy = cv[_C_CX], cv[_C_CY]
    dr = mz / cv[_C_IZ]
    fx_star = f_x_sum - f_air - mc * (2.0 * r * h_rc * dph + dr * h_rc * ph - r * r * h_pc * th)
    f_y_sum = f_yf + f_yr
    fy_star = f_y_sum - mc * (2.0 * r * h_pc * dth + dr * h_pc * th + r * r * h_rc * ph)
    thdd = (cv[_C_IY] * d[11 + _TH] + cx * fx_star / m) / cv[_C_DTH]
    phdd = (cv[_C_IX] * d[11 + _PH] + cy * fy_star / m) / cv[_C_DPH]
    a_x = (fx_star + cx * thdd) / m
    a_y = (fy_star + cy * phdd) / m
    d[11 + _TH] = thdd
    d[11 + _PH] = phdd
    for i in range(11):
        d[i] = x[11 + i]
    cpsi, spsi = math.cos(psi), math.sin(psi)
    d[_VX] = a_x + r * vy
    d[_VY] = a_y - r * vx
    d[_R] = dr
    d[_S] = vx
    d[_PSI] = r
    d[_X] = vx * cpsi - vy * spsi
    d[_Y] = vx * spsi + vy * cpsi
    for i in range(4):
        diag[_D_FT + i] = u[8 + i]
        diag[_D_FSR + i] = u[4 + i]
    for i in range(11):
        diag[_D_ACC + i] = d[11 + i]
    diag[_D_AXCG] = (f_x_sum - f_air) / m
    diag[_D_AYCG] = f_y_sum / m
    diag[_D_AX] = a_x
    diag[_D_AY] = a_y
    diag[_D_FG] = f_x_sum
    diag[_D_FG + 1] = f_yf
    diag[_D_FG + 2] = f_yr
    diag[_D_DELTA] = delta
    return _OK


@kernel
def _stage(x, c, k, out):
    """``out = x + c k``: the state of an RK4 stage."""
    for i in range(x.shape[0]):
        out[i] = x[i] + c * k[i]


@kernel
def _rk4_update(x, dt, k1, k2, k3, k4):
    """``x += dt/6 (k1 + 2 (k2 + k3) + k4)`` in place: the RK4 step."""
    c = dt / 6.0
    for i in range(x.shape[0]):
        x[i] = x[i] + c * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@kernel
def _linear_uef(x, f0, k, ecc0, out):
    """The interface-Jacobian UEF law ``f0 + k (ecc - ecc0)`` at state ``x`` into ``out`` (N)."""
    for i in range(4):
        out[i] = f0[i] + k[i] * ((x[i] - x[4 + i]) - ecc0[i])


@kernel
def _advance(
    x, t, n, dt, torque, f_act, f0, ku, ecc0, st_t, st_v, cv, cm, tk, mp, mc_, mv, road, work, seen, diag
):
    """``n`` RK4 sub-steps of ``dt`` (s) of :func:`_rhs` from ``x`` (in place), the UEF from
    :func:`_linear_uef` at every stage (f0 N, ku N/m, ecc0 m), from time ``t`` (s); the steer
    (rad) at the start, middle and end of each sub-step from the scenario's table ``st_t``,
    ``st_v`` (:attr:`Scenario.steer_table`, empty: straight on). ``work`` (6·41,) scratch;
    ``seen`` (4,) set to 1 where ``|ecc| >= gap`` after a sub-step. Returns a status code of :func:`_rhs`, or
    ``_BAD_INPUT`` (torque or f_act not finite), ``_NOT_FINITE`` (the state became non-finite),
    ``_OUT_OF_RANGE`` (beyond :data:`MAX_BODY_ANGLE` or :data:`MAX_SUSPENSION_DEFLECTION`)."""
    for i in range(4):
        if not (math.isfinite(torque[i]) and math.isfinite(f_act[i])):
            return _BAD_INPUT
    k1, k2, k3, k4, xs = (
        work[0:_N],
        work[_N : 2 * _N],
        work[2 * _N : 3 * _N],
        work[3 * _N : 4 * _N],
        work[4 * _N : 5 * _N],
    )
    u, fu = work[5 * _N : 5 * _N + 15], work[5 * _N + 15 : 5 * _N + 19]
    gap = cv[_C_GAP]
    for j in range(n):
        t_k = t + j * dt
        half = 0.5 * dt
        d0, d1, d2 = interp1(t_k, st_t, st_v), interp1(t_k + half, st_t, st_v), interp1(t_k + dt, st_t, st_v)
        _linear_uef(x, f0, ku, ecc0, fu)
        st = _rhs(x, torque, f_act, fu, d0, cv, cm, tk, mp, mc_, mv, road, k1, u, diag)
        if st != _OK:
            return st
        _stage(x, half, k1, xs)
        _linear_uef(xs, f0, ku, ecc0, fu)
        st = _rhs(xs, torque, f_act, fu, d1, cv, cm, tk, mp, mc_, mv, road, k2, u, diag)
        if st != _OK:
            return st
        _stage(x, half, k2, xs)
        _linear_uef(xs, f0, ku, ecc0, fu)
        st = _rhs(xs, torque, f_act, fu, d1, cv, cm, tk, mp, mc_, mv, road, k3, u, diag)
        if st != _OK:
            return st
        _stage(x, dt, k3, xs)
        _linear_uef(xs, f0, ku, ecc0, fu)
        st = _rhs(xs, torque, f_act, fu, d2, cv, cm, tk, mp, mc_, mv, road, k4, u, diag)
        if st != _OK:
            return st
        _rk4_update(x, dt, k1, k2, k3, k4)
        for i in range(4):
            if abs(x[i] - x[4 + i]) >= gap:
                seen[i] = 1.0
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return _NOT_FINITE
    if abs(x[_PH]) > MAX_BODY_ANGLE or abs(x[_TH]) > MAX_BODY_ANGLE:
        return _OUT_OF_RANGE
    for i in range(4):
        sd = corner_height(x[_ZC], x[_TH], x[_PH], cm[_M_LTH, i], cm[_M_LPH, i]) - x[i]
        if abs(sd) > MAX_SUSPENSION_DEFLECTION:
            return _OUT_OF_RANGE
    return _OK


@kernel
def _outputs(x, f_act, f_uef, t, st_t, st_v, seen, cv, cm, tk, mp, mc_, mv, road, work, diag, out):
    """Every output of :data:`OUTPUT_NAMES` but ``v_ref`` into ``out`` (SI units), from the state,
    f_act (N) and the UEF (N) (only ``az`` and ``rcf`` depend on them), at time ``t`` (s; the steer
    from the table ``st_t``, ``st_v``). Returns a status code."""
    delta = interp1(t, st_t, st_v)
    d, u, torque = work[0:_N], work[5 * _N : 5 * _N + 15], work[5 * _N + 15 : 5 * _N + 19]
    for i in range(4):
        torque[i] = 0.0
    st = _rhs(x, torque, f_act, f_uef, delta, cv, cm, tk, mp, mc_, mv, road, d, u, diag)
    if st != _OK:
        return st
    gap = cv[_C_GAP]
    for i in range(4):
        ecc = x[i] - x[4 + i]
        zb = corner_height(x[_ZC], x[_TH], x[_PH], cm[_M_LTH, i], cm[_M_LPH, i])
        out[i] = ecc
        out[4 + i] = x[_OM0 + i]
        out[8 + i] = zb - x[i]
        out[12 + i] = diag[_D_FT + i]
        out[16 + i] = 1.0 if seen[i] != 0.0 or abs(ecc) >= gap else 0.0
        out[20 + i] = x[i]
        out[24 + i] = x[11 + i]
        out[28 + i] = x[4 + i]
        out[32 + i] = x[15 + i]
        out[36 + i] = diag[_D_ZG + i]
    o = _O_SCALAR
    vx, vy = x[_VX], x[_VY]
    out[o + 1] = vx
    out[o + 2] = vy
    out[o + 3] = diag[_D_ACC + _ZC]
    out[o + 4] = diag[_D_AXCG]
    out[o + 5] = diag[_D_AYCG]
    out[o + 6] = x[_PH]
    out[o + 7] = x[_TH]
    out[o + 8] = x[_DPH]
    out[o + 9] = x[_DTH]
    out[o + 10] = x[_R]
    out[o + 11] = math.atan2(vy, abs(vx))
    out[o + 12] = _rcf(
        x[_PH], diag[_D_ACC + _PH], diag[_D_AYCG], x[_ZC], cv[_C_G], cv[_C_TRACKS], cv[_C_HRC], cv[_C_HC],
        cv[_C_IX], cv[_C_MC],
    )  # fmt: skip
    out[o + 13] = x[_ZC]
    out[o + 14] = x[_VZC]
    out[o + 15] = delta
    out[o + 16] = x[_S]
    return _OK
