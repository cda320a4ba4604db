"""18-DOF vehicle with Magic Formula tyres on an ISO 8608 road (paper section 2.3, eqs. 17-25).

Degrees of freedom: longitudinal, lateral and yaw of the vehicle frame; body bounce, pitch and
roll; four stator and four rotor verticals; four wheel spins. Eight relaxed tyre slips (κ', α')
are extra first-order states, plus the travelled distance, heading and position. Every vertical
state is a deviation from static equilibrium on a flat road; the vertical forces are those of
:mod:`fmus.models.vertical` (matrices generated from its force functions), with the nonlinear
pieces added here: unilateral tyres, stator-rotor contact and the UEF callable.

Planar motion in the vehicle frame (ISO 8855, origin on the roll/pitch axes under the CG):

    m (v_x' - r v_y) = sum F_x - F_air - m_c (h_pc theta'' + 2 r h_rc phi' + r' h_rc phi - r^2 h_pc theta)
    m (v_y' + r v_x) = sum F_y - m_c (-h_rc phi'' + 2 r h_pc theta' + r' h_pc theta + r^2 h_rc phi)
    I_z r' = sum (x_i F_y,i - y_i F_x,i)

The bracketed terms are the acceleration of the sprung mass's CG relative to the frame (paper
eqs. 17-18 keep the roll terms); the frame accelerations ``a_x = v_x' - r v_y``, ``a_y = v_y' +
r v_x`` drive pitch and roll (``-m_c h_pc a_x``, ``+m_c h_rc a_y``), and the pair (a_x, theta''),
(a_y, phi'') is solved together in closed form. The tyre forces act in each wheel's frame (front
wheels steered by δ), vertical load ``F_z = F_z0 + F_t`` from the tyre deflection (eq. 24), wheel
spin ``I_w ω' = T - F_x R - M_rr`` (eq. 25, rolling resistance as a moment only: eq. 17's
``F_f`` would count it twice). Details, signs and deviations: docs/model.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np

from .jit import kernel, view
from .road import RoadProfile, RoadSpec, corner_road, road_from_parameters, road_to_parameters
from .scenario import Scenario, interp1, scenario_from_parameters, scenario_to_parameters
from .tyre import MagicFormula, mf_forces, rolling_moment, slip_rates
from .vertical import (
    COORDINATES,
    CORNERS,
    STATES,
    VerticalParams,
    contact_1,
    corner_height,
    static_loads,
    vertical_matrices,
)

__all__ = [
    "VehicleParams",
    "VehicleOutputs",
    "Vehicle",
    "vehicle_from_parameters",
    "VERTICAL_PARAMETERS",
    "VEHICLE_PARAMETERS",
    "TRACK_SPACING_OF_THE_VEHICLE",
    "STATE_NAMES",
    "rcf",
    "no_uef",
    "LinearUef",
    "OUTPUT_NAMES",
    "MAX_BODY_ANGLE",
    "MAX_SUSPENSION_DEFLECTION",
]

H_MAX_MIN = 1e-6  # s: the smallest internal step accepted (a 1 ms macro step is then 1000 sub-steps)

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


def no_uef(t: float, ecc: np.ndarray) -> np.ndarray:
    """UEF callable of a vehicle without electromagnetic coupling: zero force (N)."""
    return np.zeros(4)


class LinearUef(NamedTuple):
    """The UEF law of the interface-Jacobian coupling over a step, ``f0 + k (ecc - ecc0)`` on the
    four stators (N): f0 (N) and ecc0 (m) at the step's start, k (N/m) the UEF stiffness. Passed
    to :meth:`Vehicle.advance` it is evaluated inside the compiled integrator."""

    f0: np.ndarray
    k: np.ndarray
    ecc0: np.ndarray

    def __call__(self, t: float, ecc: np.ndarray) -> np.ndarray:
        return self.f0 + self.k * (ecc - self.ecc0)

    @classmethod
    def reexpanded(cls, ecc0, f, k1, k2, k3, ecc_eval, gap: float = math.inf) -> LinearUef:
        """The law about ``ecc0`` (m) from the UEF's cubic Taylor expansion about ``ecc_eval``
        (m, within ±``gap``), where it evaluated the force f (N) and the derivatives k1 (N/m), k2
        (N/m²), k3 (N/m³) of its characteristic: force and stiffness moved to ``ecc0``, exact to
        O(d⁴) in ``d = ecc0 − ecc_eval``, so the law is the same whichever eccentricity the
        master had the UEF evaluate at.

        The characteristic ends at the air gap ``gap`` (m): beyond it the force is held and the
        stiffness is 0, so ``ecc0`` is clamped to ±gap before expanding, and the stiffness is 0
        where ``|ecc0| > gap``. At ``ecc0 == ecc_eval`` inside the gap it is
        ``LinearUef(f, k1, ecc0)`` exactly.
        """
        ecc0 = np.asarray(ecc0, dtype=float)
        d = np.minimum(np.maximum(ecc0, -gap), gap) - ecc_eval  # every vehicle step: not np.clip's cost
        f0 = f + d * (k1 + d * (0.5 * k2 + d * (k3 / 6.0)))
        k0 = k1 + d * (k2 + d * (0.5 * k3))
        k0[np.abs(ecc0) > gap] = 0.0
        return cls(f0, k0, ecc0)


@kernel
def _rcf(phi, phi_dd, a_y, z_c, g, track_sum, h_rc, h_c, i_x, m_c):
    r_max = g * track_sum / 4.0
    overturn = abs(g * h_rc * phi + (h_c + z_c) * a_y + i_x / m_c * phi_dd)
    den = 0.5 * (r_max - overturn) / r_max + 0.5
    if den < 1e-6:  # finite even far past rollover
        den = 1e-6
    return 1.0 / den - 1.0


def rcf(phi, phi_dd, a_y, z_c, p: VerticalParams):
    """Rollover critical factor (paper eqs. 26-27 as reconstructed in docs/model.md).

    The per-unit-mass roll-moment margin about the outer wheels,
    ``R = g (T_f + T_r)/4 - |g h_rc phi + (h_c + z_c) a_y + (I_x/m_c) phi''|``, normalised by its
    value at rest ``R_max = g (T_f + T_r)/4``: ``RCF = 1/(0.5 R/R_max + 0.5) - 1``. 0 at rest, 1 when
    the inner wheels lift (R = 0), larger is closer to rollover. Units: rad, rad/s^2, m/s^2, m.
    """
    return _rcf(
        float(phi), float(phi_dd), float(a_y), float(z_c), p.g, p.T_f + p.T_r, p.h_rc, p.h_c, p.I_x, p.m_c
    )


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


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and positive, got {value!r}")


@dataclass(frozen=True, eq=False)
class VehicleParams:
    """Parameters of :class:`Vehicle` (SI units; values and sources in
    docs/parameters.md).

    vertical: Table A3 (:class:`VerticalParams`). tyre: :class:`MagicFormula`.
    wheel_radius: m. rotor_inertia: kg m^2 (Table A2). wheel_inertia: kg m^2, rim and tyre spin
    inertia added to the rotor's. air_density: kg/m^3. drag_area: Cd*A, m^2.
    gap: m, stator-rotor air gap δ0 where the contact engages. contact_stiffness: N/m.
    contact_damping: N s/m. h_max: s, largest internal RK4 step.
    """

    vertical: VerticalParams = field(default_factory=VerticalParams)
    tyre: MagicFormula = field(default_factory=MagicFormula)
    wheel_radius: float = 0.3
    rotor_inertia: float = 0.02
    wheel_inertia: float = 0.8
    air_density: float = 1.206
    drag_area: float = 0.64
    gap: float = 0.8e-3
    contact_stiffness: float = 1.5e8
    contact_damping: float = 1.5e4
    h_max: float = 2.5e-4

    def __post_init__(self):
        if not isinstance(self.vertical, VerticalParams):
            raise TypeError(f"vertical must be a VerticalParams, got {type(self.vertical).__name__}")
        if not isinstance(self.tyre, MagicFormula):
            raise TypeError(f"tyre must be a MagicFormula, got {type(self.tyre).__name__}")
        for f in fields(self):
            if f.name not in ("vertical", "tyre", "contact_damping", "rotor_inertia", "drag_area"):
                _positive(f.name, getattr(self, f.name))
        for name in ("contact_damping", "rotor_inertia", "drag_area"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not self.spin_inertia > 0:
            raise ValueError(f"rotor_inertia + wheel_inertia must be positive, got {self.spin_inertia!r}")
        if self.h_max > 1e-3:
            raise ValueError(
                f"h_max must be <= 1 ms to resolve the ~100 Hz stator-rotor mode, got {self.h_max!r}"
            )
        if self.h_max < H_MAX_MIN:  # 1000 sub-steps per 1 ms macro step already; 1e-9 never ends
            raise ValueError(f"h_max must be >= {H_MAX_MIN:g} s (RK4 sub-steps per step), got {self.h_max!r}")
        w = self.contact_frequency
        if w * self.h_max > 2.0:
            v = self.vertical
            m_eff = float(np.min(v.m_s * v.m_r / (v.m_s + v.m_r)))
            raise ValueError(
                f"the engaged stator-rotor contact is too fast for h_max={self.h_max!r} s: "
                f"sqrt((contact_stiffness + k_r)/m_eff) * h_max = {w * self.h_max:.3g} > 2 (RK4 is "
                f"stable to 2.8) with contact_stiffness={self.contact_stiffness:g} N/m, "
                f"k_r={float(np.max(v.k_r)):g} N/m, m_eff={m_eff:g} kg (stator and rotor masses m_s, m_r); "
                "lower the stiffnesses or h_max, or raise the masses"
            )

    @property
    def spin_inertia(self) -> float:
        """Wheel spin inertia I_w = rotor + wheel and tyre, kg m^2."""
        return self.rotor_inertia + self.wheel_inertia

    @property
    def contact_frequency(self) -> float:
        """rad/s, stator-rotor frequency with the contact engaged (stiffest corner)."""
        v = self.vertical
        m_eff = v.m_s * v.m_r / (v.m_s + v.m_r)
        return float(np.max(np.sqrt((self.contact_stiffness + v.k_r) / m_eff)))


@dataclass(frozen=True, eq=False)
class VehicleOutputs:
    """Every reported signal at one instant (SI units; per-corner arrays in ``CORNERS`` order).

    ecc: z_s - z_r (m). omega: wheel spin (rad/s). v_ref: reference speed (m/s). vx, vy: frame
    velocity (m/s). az: body vertical acceleration at the CG (m/s^2). ax, ay: acceleration of the
    vehicle's mass centre, external forces / total mass (m/s^2). susp_defl: z_b - z_s (m).
    tire_load: dynamic tyre load F_z - F_z0 (N). roll, pitch (rad), roll_rate, pitch_rate
    (rad/s), yaw_rate (rad/s), sideslip (rad), rcf (-), contact: 1 where the stator touched the
    rotor during the last step or touches now. zc, vzc (m, m/s), zs, vzs, zr, vzr (m, m/s), zg
    road height under the wheel (m), steer: front-wheel angle (rad), distance (m).
    """

    t: float
    ecc: np.ndarray
    omega: np.ndarray
    v_ref: float
    vx: float
    vy: float
    az: float
    ax: float
    ay: float
    susp_defl: np.ndarray
    tire_load: np.ndarray
    roll: float
    pitch: float
    roll_rate: float
    pitch_rate: float
    yaw_rate: float
    sideslip: float
    rcf: float
    contact: np.ndarray
    zc: float
    vzc: float
    zs: np.ndarray
    vzs: np.ndarray
    zr: np.ndarray
    vzr: np.ndarray
    zg: np.ndarray
    steer: float
    distance: float


class Vehicle:
    """The 18-DOF vehicle on a road, driven through a scenario.

    ``Vehicle(params, road, scenario)``: ``road`` a :class:`RoadProfile` (default flat),
    ``scenario`` a :class:`Scenario` (default standing still). The vehicle starts in steady
    state at ``scenario.initial_speed`` (wheels at v/R, zero slip) in vertical equilibrium.
    """

    def __init__(self, params: VehicleParams | None = None, road: RoadProfile | None = None, scenario=None):
        self.params = p = VehicleParams() if params is None else params
        if not isinstance(p, VehicleParams):
            raise TypeError(f"params must be a VehicleParams, got {type(p).__name__}")
        self.road = RoadProfile(RoadSpec(gd_n0=0.0)) if road is None else road
        if scenario is None:
            scenario = Scenario("standstill", "constant", 0.0, 0.0, duration=3600.0)
        self.scenario = scenario
        self._steered = scenario.kind == "fishhook"
        v = p.vertical
        self._vp = v
        self._mf = p.tyre
        self._static = static_loads(v)
        self._f0 = self._static.tyre.copy()
        self._wheelbase = v.wheelbase
        self._m = v.m_total
        self._R = p.wheel_radius
        self._Iw = p.spin_inertia
        self._half_rho_cda = 0.5 * p.air_density * p.drag_area
        self._xi = -v.lever_theta  # wheel positions ahead of the CG, m
        self._yi = v.lever_phi  # wheel positions left of the CG, m
        self._axle_geometry = (v.a, -v.b, v.T_f / 2, v.T_r / 2)  # x front, x rear, y left f/r

        # vertical matrices in this layout, the tyre taken out (it is unilateral here)
        mats = vertical_matrices(v)
        e_r = np.zeros((4, 11))
        e_r[np.arange(4), [COORDINATES.index(f"zr_{c}") for c in CORNERS]] = 1.0
        k_nt = mats.K - mats.B_zg @ e_r
        b_t = mats.B_zg / v.k_t  # unit upward force on each rotor
        pp = _PERM
        minv = 1.0 / np.diag(mats.M)[pp]
        self._aqv = -minv[:, None] * np.hstack([k_nt[pp][:, pp], mats.C[pp][:, pp]])
        self._bf = minv[:, None] * np.hstack([mats.B_act[pp], mats.B_uef[pp], b_t[pp], mats.B_ground[pp]])
        # a_x, a_y act on pitch and roll only; keep their coefficients for the coupled solve
        ba = mats.B_a[pp]
        i_th, i_ph = 9, 10
        if np.count_nonzero(ba) != 2 or ba[i_th, 1] != 0 or ba[i_ph, 0] != 0:
            raise AssertionError("a_x, a_y must act on pitch and roll only")
        cx, cy = float(ba[i_th, 0]), float(ba[i_ph, 1])  # -m_c h_pc, +m_c h_rc
        xa, xb, ya, yb = self._axle_geometry
        road = self.road
        cv = np.zeros(_N_C)
        for index, value in (
            (_C_R, self._R), (_C_IW, self._Iw), (_C_DRAG, self._half_rho_cda), (_C_M, self._m),
            (_C_MC, v.m_c), (_C_IZ, v.I_z), (_C_HRC, v.h_rc), (_C_HPC, v.h_pc), (_C_CX, cx),
            (_C_CY, cy), (_C_IY, v.I_y), (_C_IX, v.I_x), (_C_DTH, v.I_y - cx**2 / self._m),
            (_C_DPH, v.I_x - cy**2 / self._m), (_C_XA, xa), (_C_XB, xb), (_C_YA, ya), (_C_YB, yb),
            (_C_GAP, p.gap), (_C_KC, p.contact_stiffness), (_C_CC, p.contact_damping),
            (_C_INVH, road._inv_h), (_C_LAST, road.last_interval), (_C_LENGTH, road.length),
            (_C_WB, self._wheelbase), (_C_G, v.g), (_C_TRACKS, v.T_f + v.T_r), (_C_HC, v.h_c),
        ):  # fmt: skip
            cv[index] = value
        # what the kernels get (jit.view: the arrays, or memoryviews of them in plain Python)
        self._cm_array = np.ascontiguousarray(
            np.stack([self._f0, v.k_t, self._xi, self._yi, v.lever_theta, v.lever_phi]), dtype=float
        )
        self._consts = tuple(
            view(a)
            for a in (
                cv,
                self._cm_array,
                np.array(self._mf.constants),
                *_sparse_rows(np.hstack([self._aqv, self._bf])),
                road.table,
            )
        )
        self._work = view(np.zeros(6 * _N))
        self._diag_vec = np.zeros(_N_D)
        self._diag_view = view(self._diag_vec)
        self._scratch = view(np.zeros(_N_D))
        self._u = view(np.zeros(15))
        self._zeros = np.zeros(4)
        self._v_const = scenario.constant_speed
        self._steer_table = tuple(view(np.ascontiguousarray(row)) for row in scenario.steer_table)
        self._stored = False
        self.reset()

    # -- state ----------------------------------------------------------------------------------
    def reset(self):
        """Steady state at the scenario's initial speed, vertical equilibrium, t = 0."""
        v0 = float(self.scenario.initial_speed)
        self.t = 0.0
        self.x = np.zeros(_N)
        self.x[_VX] = v0
        self.x[_OM] = v0 / self._R
        self._contact_seen = np.zeros(4, dtype=bool)

    @property
    def state(self) -> np.ndarray:
        """Copy of the state vector (names in ``STATE_NAMES``)."""
        return self.x.copy()

    def set_state(self, x, t: float | None = None):
        """Replace the state (and optionally the time), e.g. to restore a saved one."""
        x = np.array(x, dtype=float)
        if x.shape != (_N,) or not np.all(np.isfinite(x)):
            raise ValueError(f"state must be {_N} finite values")
        self.x = x
        if t is not None:
            self.t = float(t)

    def vertical_state(self) -> np.ndarray:
        """The vertical states in the DMPC order :data:`fmus.models.vertical.STATES`."""
        return self.x[_DMPC_INDEX]

    def set_vertical_state(self, xv):
        """Set the vertical states from a vector in :data:`fmus.models.vertical.STATES` order."""
        xv = np.asarray(xv, dtype=float)
        if xv.shape != (22,):
            raise ValueError("vertical state must have 22 values")
        self.x[_DMPC_INDEX] = xv

    def ecc(self) -> np.ndarray:
        """Eccentricity z_s - z_r of the four motors (m)."""
        return self.x[_ZS] - self.x[_ZR]

    # -- right-hand side ------------------------------------------------------------------------
    def _steer(self, t: float) -> float:
        return float(self.scenario.steer(t)) if self._steered else 0.0

    def _kernel_error(self, status: int, diag: np.ndarray, t: float, h: float | None = None) -> Exception:
        """The exception of a kernel's status code (the messages the model has always given);
        ``diag`` the diagnostics vector the kernel wrote."""
        if status == _BEYOND_ROAD:
            s = float(diag[_D_ZG])
            return ValueError(f"s_front = {s!r} m is beyond the road length {self.road.length!r} m")
        if status == _DIVERGED:
            return FloatingPointError("the travelled distance became non-finite (the state diverged)")
        if status == _TYRE_INPUT:
            return ValueError("tyre_forces: non-finite input (the vehicle state diverged)")
        if status == _BAD_INPUT:
            return ValueError("torque and f_act must be finite")
        if h is not None:
            return FloatingPointError(f"vehicle state became non-finite in [{t!r}, {t + h!r}] s")
        return FloatingPointError(f"vehicle kernel failed with status {status}")

    def derivatives(self, t, x, torque, f_act, uef, delta=None, store: bool = False) -> np.ndarray:
        """dx/dt at (t, x) with inputs held: torque (N m), f_act (N), uef(t, ecc) -> N on the stator.

        ``delta`` (rad) overrides the scenario's steer. With ``store`` the intermediate signals are
        kept for :meth:`diagnostics`.
        """
        x = np.ascontiguousarray(x, dtype=float)
        if delta is None:
            delta = self._steer(t)
        f_uef = np.ascontiguousarray(uef(t, x[_ZS] - x[_ZR]), dtype=float).reshape(4)
        d = np.empty(_N)
        diag = self._diag_view if store else self._scratch
        status = _rhs(
            view(x), view(_vector4(torque)), view(_vector4(f_act)), view(f_uef), float(delta),
            *self._consts, view(d), self._u, diag,
        )  # fmt: skip
        if status != _OK:
            raise self._kernel_error(status, diag, t)
        self._stored = self._stored or bool(store)
        return d

    def diagnostics(self) -> dict:
        """Intermediate signals of the last ``derivatives(..., store=True)`` call: road heights
        ``zg``, dynamic tyre forces ``f_t``, loads ``fz``, tyre forces ``fx``, ``fy`` (wheel frames),
        vertical accelerations ``acc`` (layout order), ``ax_cg``, ``ay_cg``, the frame
        accelerations ``a_x``, ``a_y``, ``f_ground`` = (F_X, F_yf, F_yr), the stator-rotor force
        ``f_stator_rotor`` (UEF + contact) and the steer ``delta`` (SI units)."""
        if not self._stored:
            return {}
        g = self._diag_vec.copy()
        return dict(
            zg=g[_D_ZG : _D_ZG + 4],
            f_t=g[_D_FT : _D_FT + 4],
            fz=g[_D_FZ : _D_FZ + 4],
            fx=g[_D_FX : _D_FX + 4],
            fy=g[_D_FY : _D_FY + 4],
            acc=g[_D_ACC : _D_ACC + 11],
            ax_cg=float(g[_D_AXCG]),
            ay_cg=float(g[_D_AYCG]),
            a_x=float(g[_D_AX]),
            a_y=float(g[_D_AY]),
            f_ground=tuple(g[_D_FG : _D_FG + 3].tolist()),
            f_stator_rotor=g[_D_FSR : _D_FSR + 4],
            delta=float(g[_D_DELTA]),
        )

    # -- integration ----------------------------------------------------------------------------
    def advance(self, t: float, h: float, torque, f_act, uef=None):
        """Integrate over [t, t + h] with the inputs held: torque[4] (N m), f_act[4] (N).

        ``uef`` gives the force on the four stators (N): None (no UEF), a :class:`LinearUef`
        (evaluated inside the compiled integrator) or any callable ``uef(t, ecc[4])``, evaluated
        at every RK4 stage. The step is split into ``ceil(h / h_max)`` equal RK4 sub-steps, so any
        h works and the result does not depend on how [0, T] is cut into macro steps beyond that.
        """
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"step must be positive and finite, got {h!r}")
        if abs(t - self.t) > 0.5 * self.params.h_max:
            raise ValueError(f"advance from t={t!r} s but the vehicle is at t={self.t!r} s")
        torque, f_act = _vector4(torque), _vector4(f_act)
        n = max(1, math.ceil(h / self.params.h_max - 1e-9))
        dt = h / n
        x = self.x.copy()
        seen = np.zeros(4)
        if uef is None or isinstance(uef, LinearUef):
            law = LinearUef(self._zeros, self._zeros, self._zeros) if uef is None else uef
            vectors = (torque, f_act, _vector4(law.f0), _vector4(law.k), _vector4(law.ecc0))
            status = _advance(
                view(x), float(t), n, dt, *(view(a) for a in vectors), *self._steer_table, *self._consts,
                self._work, view(seen), self._scratch,
            )  # fmt: skip
        elif not (np.all(np.isfinite(torque)) and np.all(np.isfinite(f_act))):
            status = _BAD_INPUT
        else:
            status = self._advance_callable(x, t, n, dt, torque, f_act, uef, seen)
            if status == _OK:
                self._check_validity(x, t + h)
        if status == _OUT_OF_RANGE:
            self._check_validity(x, t + h)
        if status != _OK:
            raise self._kernel_error(status, self._scratch, t, h)
        self.x = x
        self.t = t + h
        self._contact_seen = seen != 0.0

    def _advance_callable(self, x, t, n, dt, torque, f_act, uef, seen) -> int:
        """:func:`_advance` with the UEF from a Python callable at every stage (the reference's
        exact coupling): the same kernels, the stage loop in Python."""
        work = np.zeros((5, _N))
        k1, k2, k3, k4, xs = (view(row) for row in work)
        xv, tv, fv, u, gap = view(x), view(torque), view(f_act), self._u, self.params.gap
        for j in range(n):
            tk = t + j * dt
            half = 0.5 * dt
            for ki, (tau, c, src, dst) in enumerate(
                (
                    (tk, 0.0, k1, k1),
                    (tk + half, half, k1, k2),
                    (tk + half, half, k2, k3),
                    (tk + dt, dt, k3, k4),
                )
            ):
                if ki == 0:
                    state, sv = x, xv
                else:
                    _stage(xv, c, src, xs)
                    state, sv = work[4], xs
                f_uef = np.ascontiguousarray(uef(tau, state[_ZS] - state[_ZR]), dtype=float).reshape(4)
                delta = interp1(tau, *self._steer_table)
                status = _rhs(sv, tv, fv, view(f_uef), delta, *self._consts, dst, u, self._scratch)
                if status != _OK:
                    return status
            _rk4_update(xv, dt, k1, k2, k3, k4)
            seen[np.abs(x[_ZS] - x[_ZR]) >= gap] = 1.0
        return _OK if np.all(np.isfinite(x)) else _NOT_FINITE

    def _check_validity(self, x: np.ndarray, t: float) -> None:
        """Refuse to go on where the model no longer holds rather than report garbage: body
        angles beyond :data:`MAX_BODY_ANGLE` (small-angle body kinematics) or a suspension
        deflection beyond :data:`MAX_SUSPENSION_DEFLECTION` (linear springs, no bump stops)."""
        for name, value in (("roll", x[_PH]), ("pitch", x[_TH])):
            if abs(value) > MAX_BODY_ANGLE:
                raise FloatingPointError(
                    f"vehicle left the model's range at t={t:.6g} s: {name} {value:.3g} rad "
                    f"(|{name}| ≤ {MAX_BODY_ANGLE} rad: small-angle body kinematics)"
                )
        zc, th, ph = float(x[_ZC]), float(x[_TH]), float(x[_PH])
        lt, lp = self._cm_array[_M_LTH].tolist(), self._cm_array[_M_LPH].tolist()
        sd = [corner_height(zc, th, ph, lt[i], lp[i]) - float(x[i]) for i in range(4)]
        i = max(range(4), key=lambda j: abs(sd[j]))
        if abs(sd[i]) > MAX_SUSPENSION_DEFLECTION:
            raise FloatingPointError(
                f"vehicle left the model's range at t={t:.6g} s: suspension deflection "
                f"{sd[i]:.3g} m at {CORNERS[i]} (≤ {MAX_SUSPENSION_DEFLECTION} m: linear springs, no "
                "bump stops)"
            )

    # -- outputs --------------------------------------------------------------------------------
    def outputs_into(self, out: np.ndarray, f_act=None, uef=None) -> None:
        """Every reported signal, in :data:`OUTPUT_NAMES` order (SI units), into ``out`` from the
        current state and inputs (only ``az`` and ``rcf`` depend on the inputs: f_act[4] (N) and
        ``uef`` as in :meth:`advance`, default none)."""
        f_act = self._zeros if f_act is None else _vector4(f_act)
        x = self.x
        if uef is None:
            f_uef = self._zeros
        else:
            f_uef = np.ascontiguousarray(uef(self.t, x[_ZS] - x[_ZR]), dtype=float).reshape(4)
        status = _outputs(
            view(x), view(f_act), view(f_uef), float(self.t), *self._steer_table,
            view(self._contact_seen.astype(float)),
            *self._consts, self._work, self._diag_view, view(out),
        )  # fmt: skip
        if status != _OK:
            raise self._kernel_error(status, self._diag_vec, self.t)
        self._stored = True
        v_ref = self._v_const
        out[_O_VREF] = float(self.scenario.speed(self.t)) if v_ref is None else v_ref

    def outputs(self, f_act=None, uef=None) -> VehicleOutputs:
        """Every reported signal from the current state and inputs (only ``az`` and ``rcf`` depend
        on the inputs, through f_act[4], N)."""
        out = np.empty(len(OUTPUT_NAMES))
        self.outputs_into(out, f_act, uef)
        values = {}
        for j, base in enumerate(_CORNER_OUTPUTS):
            values[base] = out[4 * j : 4 * j + 4].copy()
        for j, name in enumerate(_SCALAR_OUTPUTS):
            values[name] = float(out[_O_SCALAR + j])
        return VehicleOutputs(t=self.t, **values)


def _sparse_rows(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row pointers, column indices and values of the nonzeros of ``m``, row by row."""
    rows, cols = np.nonzero(m)
    ptr = np.searchsorted(rows, np.arange(m.shape[0] + 1)).astype(np.int64)
    return ptr, cols.astype(np.int64), np.ascontiguousarray(m[rows, cols], dtype=float)


def _vector4(value) -> np.ndarray:
    """A contiguous float64 (4,) copy or view of ``value`` (the kernels' per-corner inputs)."""
    a = np.asarray(value, dtype=float)
    if a.shape != (4,) or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=float).reshape(4)
    return a


# -- construction from flat parameters (the FMU's parameter names) --------------------------------
VERTICAL_PARAMETERS = (
    "m_c", "m_s", "m_r", "I_x", "I_y", "I_z", "k_s_front", "k_s_rear", "c_s_front", "c_s_rear",
    "k_r", "k_t", "T_f", "T_r", "a", "b", "h_pc", "h_rc", "h_c", "g",
)  # fmt: skip
VEHICLE_PARAMETERS = tuple(f.name for f in fields(VehicleParams) if f.name not in ("vertical", "tyre"))
_ROAD_PARAMETERS = tuple(road_to_parameters(RoadSpec()))
#: ``road_track_spacing`` value meaning "the wheel paths are the vehicle's: (T_f + T_r)/2".
TRACK_SPACING_OF_THE_VEHICLE = -1.0
_SCENARIO_PARAMETERS = tuple(scenario_to_parameters(Scenario("x", "constant", 1.0, 1.0, duration=1.0)))


def vehicle_from_parameters(values) -> Vehicle:
    """The :class:`Vehicle` described by flat parameters, as the ``VehicleRoad`` FMU names them.

    ``values`` maps every name of :data:`VERTICAL_PARAMETERS` (Table A3; ``k_s_front`` etc. for
    the axle pairs), ``tyre_<field>`` for every :class:`MagicFormula` field,
    :data:`VEHICLE_PARAMETERS`, the road's (:func:`road_to_parameters`) and the scenario's
    (:func:`scenario_to_parameters`) to a value in SI units. The FMU and the monolithic
    reference both build their vehicle here. Raises KeyError naming a missing parameter.
    """
    g = values.__getitem__
    vertical = VerticalParams(
        **{n: g(n) for n in VERTICAL_PARAMETERS if not n.startswith(("k_s_", "c_s_"))},
        k_s=(g("k_s_front"),) * 2 + (g("k_s_rear"),) * 2,
        c_s=(g("c_s_front"),) * 2 + (g("c_s_rear"),) * 2,
    )
    tyre = MagicFormula(**{f.name: float(g(f"tyre_{f.name}")) for f in fields(MagicFormula)})
    params = VehicleParams(vertical=vertical, tyre=tyre, **{n: float(g(n)) for n in VEHICLE_PARAMETERS})
    road_values = {n: g(n) for n in _ROAD_PARAMETERS}
    if road_values["road_track_spacing"] == TRACK_SPACING_OF_THE_VEHICLE:
        road_values["road_track_spacing"] = 0.5 * (vertical.T_f + vertical.T_r)
    road = RoadProfile(road_from_parameters(road_values))
    scenario = scenario_from_parameters({n: g(n) for n in _SCENARIO_PARAMETERS})
    return Vehicle(params, road, scenario)
