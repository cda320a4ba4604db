"""In-wheel motor drive: PMSM in the rotor (dq) frame, speed PI, deadbeat predictive current control.

One drive per wheel (paper section 2.2, eqs. 11-16, Table A2). The drive takes the wheel's
mechanical speed ``omega`` as an input (the rotor inertia belongs to the vehicle's wheel-spin
equation) and returns the electromagnetic torque and the phase currents for the UEF model.

Signal chain, evaluated at every control instant ``t0 + k*ts``:

1. speed loop: PI on ``v_ref - vx`` plus feed-forward of the filtered reference acceleration gives
   a longitudinal force demand at the tyre (N), converted to a q-current reference;
   the reference is clamped to the currents the inverter can hold in steady state (current limit
   and voltage limit at the present speed), with conditional-integration anti-windup;
2. current loop: deadbeat predictive control on the exact zero-order-hold model of the dq
   equations, with one control period of computation delay compensated (the voltage computed at
   instant k is applied over ``[k+1, k+2]``, so the current reaches its reference at ``k+2``);
3. inverter: average-value model (no switching ripple, no dead time) that holds the commanded dq
   voltage over the period, limited to the circle inscribed in the SVPWM hexagon
   (``|u_dq| <= v_dc/sqrt(3)``, amplitude-invariant, i.e. phase-voltage peak).

The electrical plant is integrated exactly (linear RL + back-EMF, speed held) over every interval
between control instants and communication points, so the result does not depend on the macro
step. Complex notation: ``i = i_d + j*i_q``, ``u = u_d + j*u_q``; with ``L_d = L_q = L``

    L di/dt = u - R*i - j*omega_e*L*i - j*omega_e*psi_f.

Conventions (docs/conventions.md): ``theta_e = p*theta_m``, amplitude-invariant Park transform,
positive phase sequence a, b, c, ``T = 1.5*p*psi_f*i_q``.

The parameters (:class:`DriveParams`) and the DpccDrive FMU's table are
:mod:`fmus.models.drive_params` (their names stay importable from here).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from .drive_params import DPCC_DRIVE_PARAMETERS, DRIVE_PARAMETERS, QUARTER_MASS, DriveParams, speed_pi_gains
from .jit import kernel, view
from .motor import phase_currents, phase_currents_1
from .params import fields_from_parameters

__all__ = [  # the parameters' names (fmus/models/drive_params.py) stay importable from here
    "QUARTER_MASS",
    "DriveParams",
    "DriveOutputs",
    "DpccDriveModel",
    "DPCC_DRIVE_PARAMETERS",
    "DRIVE_PARAMETERS",
    "drive_from_parameters",
    "speed_pi_gains",
    "discretise",
    "discretise_euler",
    "deadbeat_voltage",
    "limit_voltage",
    "steady_voltage",
    "q_current_range",
    "park",
    "inverse_park",
    "electromagnetic_torque",
]

TWO_PI = 2.0 * math.pi
_A = cmath.exp(2j * math.pi / 3)  # 120 degree operator of the Park transform
V_SMOOTH = 0.1  # m/s: the rolling-resistance feed-forward changes sign smoothly through standstill


# -- plain functions (complex dq phasors; numpy arrays where it makes sense) ----------------------


@kernel
def discretise(r: float, l: float, omega_e: float, dt: float) -> tuple[complex, complex]:
    """Exact zero-order-hold discretisation over ``dt`` (s) of the dq RL dynamics at electrical speed
    ``omega_e`` (rad/s): ``i(t+dt) = a*i(t) + b*(u - j*omega_e*psi_f)`` with u held; r in Ohm, l in H;
    b in A/V."""
    z = complex(r, omega_e * l)  # impedance R + j*omega_e*L
    a = cmath.exp(-z / l * dt)
    return a, (1.0 - a) / z


@kernel
def discretise_euler(r: float, l: float, omega_e: float, dt: float) -> tuple[complex, complex]:
    """Forward-Euler counterpart of :func:`discretise` (the paper's eq. 16)."""
    return 1.0 - complex(r, omega_e * l) * dt / l, complex(dt / l, 0.0)


@kernel
def deadbeat_voltage(
    i_ref: complex,
    i_meas: complex,
    u_applied: complex,
    emf: complex,
    a: complex,
    b: complex,
    d: complex = 0j,
) -> tuple[complex, complex]:
    """Deadbeat voltage (V) with one period of delay compensation, and the predicted next current.

    ``i_meas`` (A) is sampled at instant k while ``u_applied`` (computed at k-1) acts over
    [k, k+1]; the prediction ``i(k+1) = a*i_meas + b*(u_applied - emf + d)`` is stepped once more
    so that ``i(k+2) = i_ref`` (A). ``emf = j*omega_e*psi_f`` (V), ``d`` an estimated voltage
    disturbance (V, model error); a, b from :func:`discretise`. Returns ``(u, i(k+1))``.
    """
    i_next = a * i_meas + b * (u_applied - emf + d)
    return (i_ref - a * i_next) / b + emf - d, i_next


@kernel
def limit_voltage(u: complex, u_max: float) -> tuple[complex, bool]:
    """Radial projection of ``u`` onto the disc ``|u| <= u_max`` (V) and whether it was limited.

    With L_d = L_q the one-step dynamics are a complex scalar, so the radial projection is the
    admissible voltage whose next current lies closest to the deadbeat target."""
    mag = abs(u)
    if mag <= u_max:
        return u, False
    return u * (u_max / mag), True


@kernel
def steady_voltage(i: complex, r: float, l: float, omega_e: float, psi_f: float) -> complex:
    """Steady-state dq voltage (V) that holds current ``i`` (A) at ``omega_e`` (rad/s)."""
    return complex(r, omega_e * l) * i + 1j * omega_e * psi_f


@kernel
def q_current_range(
    omega_e: float, r: float, l: float, psi_f: float, u_lim: float, i_max: float
) -> tuple[float, float]:
    """Interval of i_q (A, with i_d = 0) held in steady state with ``|u| <= u_lim`` and ``|i| <= i_max``.

    ``|u|² = (R² + ω²L²)·i_q² + 2·R·ω·ψ·i_q + ω²ψ² <= u_lim²``. Beyond the speed where the back-EMF
    alone exceeds ``u_lim`` no i_q is feasible; both bounds are then the i_q of least voltage.
    """
    qa = r * r + (omega_e * l) ** 2
    qb = r * omega_e * psi_f
    qc = (omega_e * psi_f) ** 2 - u_lim * u_lim
    disc = qb * qb - qa * qc
    centre = -qb / qa
    if disc <= 0.0:
        c = min(max(centre, -i_max), i_max)
        return c, c
    half = math.sqrt(disc) / qa
    lo, hi = max(centre - half, -i_max), min(centre + half, i_max)
    if lo > hi:  # feasible voltage set lies outside the current limit
        c = min(max(centre, -i_max), i_max)
        return c, c
    return lo, hi


def park(i_a, i_b, i_c, theta_e):
    """Amplitude-invariant Park transform (conventions.md): returns (i_d, i_q); numpy-friendly."""
    s = (2.0 / 3.0) * (np.asarray(i_a) + _A * np.asarray(i_b) + _A.conjugate() * np.asarray(i_c))
    dq = s * np.exp(-1j * np.asarray(theta_e))
    return np.real(dq), np.imag(dq)


inverse_park = phase_currents  # (i_d, i_q, theta_e) -> (i_a, i_b, i_c); defined with the winding


def electromagnetic_torque(i_d, i_q, psi_f: float, pole_pairs: int, l_d: float = 0.0, l_q: float = 0.0):
    """Electromagnetic torque (N·m): ``1.5*p*(psi_f*i_q + (L_d - L_q)*i_d*i_q)``; currents in A."""
    return 1.5 * pole_pairs * (psi_f * np.asarray(i_q) + (l_d - l_q) * np.asarray(i_d) * np.asarray(i_q))


# -- the model object -----------------------------------------------------------------------------


@dataclass(frozen=True)
class DriveOutputs:
    """Drive state at a communication point (SI units)."""

    torque: float  # N·m, electromagnetic torque on the rotor (positive drives forward)
    i_a: float  # A, phase currents
    i_b: float
    i_c: float
    theta_e: float  # rad, electrical angle, wrapped to [0, 2*pi)
    i_d: float  # A
    i_q: float  # A
    u_d: float  # V, dq voltage applied over the control period up to this point (0 before any)
    u_q: float  # V
    i_q_ref: float  # A, q-current reference of the latest control instant


# -- the compiled drive: state and parameters as float vectors ------------------------------------
# state (complex values as re, im pairs; flags 0/1)
(_S_I, _S_U, _S_UNEXT, _S_SAT, _S_DHAT, _S_HASPRED, _S_IPRED, _S_XINT, _S_IQREF, _S_HASVF, _S_VF,
 _S_STARTED, _S_THETA, _S_HASOM, _S_OMLAST, _S_TLAST, _S_T, _S_T0, _S_K, _S_KEY, _S_PLANT, _S_CTRL,
 _S_EMF, _S_IQLO, _S_IQHI) = (0, 2, 4, 6, 7, 9, 10, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24,
                              25, 29, 33, 34, 35)  # fmt: skip
_N_S = 36
# parameters
(_P_RS, _P_LS, _P_POLES, _P_PSI, _P_TS, _P_UMAX, _P_ULIM, _P_IMAX, _P_SCALE, _P_KP, _P_KI, _P_FFM,
 _P_RF, _P_RD, _P_TAUFF, _P_ALPHA, _P_RC, _P_LC, _P_DOB, _P_EULER, _P_STEADY, _P_XPRESET,
 _N_P) = range(23)  # fmt: skip


@kernel
def _c(s, j):
    """The complex number stored at ``s[j], s[j + 1]``."""
    return complex(s[j], s[j + 1])


@kernel
def _put(s, j, z):
    s[j] = z.real
    s[j + 1] = z.imag


@kernel
def _road_load(p, v_ref):
    """N, feed-forward of the per-wheel road load at the reference speed (the integrator only has
    to take the model error); the rolling resistance changes sign smoothly over V_SMOOTH."""
    return p[_P_RF] * v_ref / math.sqrt(v_ref * v_ref + V_SMOOTH * V_SMOOTH) + p[_P_RD] * v_ref * abs(v_ref)


@kernel
def _propagate(s, p, dt, omega_e, tol):
    """The exact plant over ``dt`` (s) with the applied voltage held."""
    if dt <= tol:
        return
    if abs(dt - p[_P_TS]) <= tol:
        a, b = _c(s, _S_PLANT), _c(s, _S_PLANT + 2)
    else:
        a, b = discretise(p[_P_RS], p[_P_LS], omega_e, dt)
    _put(s, _S_I, a * _c(s, _S_I) + b * (_c(s, _S_U) - complex(0.0, s[_S_EMF])))


@kernel
def _control(s, p, v_ref, vx, omega_e, override, iq_override):
    """One control instant: speed PI with feed-forward and anti-windup, deadbeat current control
    with delay compensation and the disturbance observer, the voltage limit."""
    psi = p[_P_PSI]
    emf_c = complex(0.0, omega_e * psi)
    i = _c(s, _S_I)
    if s[_S_STARTED] == 0.0:  # as if running: hold the preset current over the first period
        s[_S_STARTED] = 1.0
        s[_S_HASVF] = 1.0
        s[_S_VF] = v_ref
        if p[_P_STEADY] != 0.0 and not override:
            lo, hi = s[_S_IQLO], s[_S_IQHI]
            f = p[_P_KP] * (v_ref - vx) + _road_load(p, v_ref)
            i = complex(0.0, min(max(f, lo * p[_P_SCALE]), hi * p[_P_SCALE]) / p[_P_SCALE])
            _put(s, _S_I, i)
        elif p[_P_STEADY] == 0.0:  # the preset torque is held: the integrator takes the rest
            s[_S_XINT] = p[_P_XPRESET] - _road_load(p, v_ref)
        u, _ = limit_voltage(steady_voltage(i, p[_P_RC], p[_P_LC], omega_e, psi), p[_P_UMAX])
        _put(s, _S_U, u)
    else:
        s[_S_U], s[_S_U + 1] = s[_S_UNEXT], s[_S_UNEXT + 1]
    lo, hi = s[_S_IQLO], s[_S_IQHI]
    if not override:
        e = v_ref - vx
        a_ff = (v_ref - s[_S_VF]) / p[_P_TAUFF]  # dirty derivative: exact slope on a ramp
        s[_S_VF] += (v_ref - s[_S_VF]) * p[_P_ALPHA]
        scale = p[_P_SCALE]
        f_lo, f_hi = lo * scale, hi * scale
        f_un = p[_P_FFM] * a_ff + _road_load(p, v_ref) + p[_P_KP] * e + s[_S_XINT]
        f = min(max(f_un, f_lo), f_hi)
        # conditional integration: no integration that drives further into a current/voltage limit
        wind_up = (f_un >= f_hi and e > 0) or (f_un <= f_lo and e < 0)
        if s[_S_SAT] != 0.0 and (s[_S_IQREF] - i.imag) * e > 0:
            wind_up = True
        if not wind_up:
            s[_S_XINT] += p[_P_KI] * e * p[_P_TS]
        s[_S_IQREF] = f / scale
    else:
        s[_S_IQREF] = min(max(iq_override, lo), hi)
    a, b = _c(s, _S_CTRL), _c(s, _S_CTRL + 2)
    if s[_S_HASPRED] != 0.0 and p[_P_DOB] > 0.0:
        # prediction error -> lumped voltage error; zero with an exact model (pure deadbeat)
        _put(s, _S_DHAT, _c(s, _S_DHAT) + p[_P_DOB] * (i - _c(s, _S_IPRED)) / b)
    u, i_pred = deadbeat_voltage(complex(0.0, s[_S_IQREF]), i, _c(s, _S_U), emf_c, a, b, _c(s, _S_DHAT))
    s[_S_HASPRED] = 1.0
    _put(s, _S_IPRED, i_pred)
    u_next, saturated = limit_voltage(u, p[_P_UMAX])
    _put(s, _S_UNEXT, u_next)
    s[_S_SAT] = 1.0 if saturated else 0.0


@kernel
def _drive_advance(s, p, t, h, v_ref, vx, omega, override, iq_override):
    """:meth:`DpccDriveModel.advance` on the state vector ``s`` (in place) with parameters ``p``."""
    ts = p[_P_TS]
    tol = 1e-9 * ts
    omega_e = p[_P_POLES] * omega
    if omega_e != s[_S_KEY]:  # discretisations and limits change only with the speed
        s[_S_KEY] = omega_e
        a, b = discretise(p[_P_RS], p[_P_LS], omega_e, ts)
        _put(s, _S_PLANT, a)
        _put(s, _S_PLANT + 2, b)
        if p[_P_EULER] != 0.0:
            a, b = discretise_euler(p[_P_RC], p[_P_LC], omega_e, ts)
        else:
            a, b = discretise(p[_P_RC], p[_P_LC], omega_e, ts)
        _put(s, _S_CTRL, a)
        _put(s, _S_CTRL + 2, b)
        s[_S_EMF] = omega_e * p[_P_PSI]
        s[_S_IQLO], s[_S_IQHI] = q_current_range(
            omega_e, p[_P_RC], p[_P_LC], p[_P_PSI], p[_P_ULIM], p[_P_IMAX]
        )
    t_end = t + h
    t_cur = s[_S_T]
    while True:
        t_next = s[_S_T0] + s[_S_K] * ts
        if t_next > t_end - tol:
            break
        _propagate(s, p, t_next - t_cur, omega_e, tol)
        t_cur = t_next
        _control(s, p, v_ref, vx, omega_e, override, iq_override)
        s[_S_K] += 1.0
    _propagate(s, p, t_end - t_cur, omega_e, tol)
    s[_S_T] = t_end
    # Electrical angle: omega extrapolated linearly from the previous communication point.
    # A held omega would make theta_e lag by p*(d omega/dt)*h/2 per unit time, i.e. depend
    # on h; the extrapolated integral telescopes to the trapezoidal rule (no noise gain).
    slope = 0.0
    if s[_S_HASOM] != 0.0 and t > s[_S_TLAST]:
        slope = (omega - s[_S_OMLAST]) / (t - s[_S_TLAST])
    s[_S_HASOM] = 1.0
    s[_S_OMLAST], s[_S_TLAST] = omega, t
    s[_S_THETA] = (s[_S_THETA] + p[_P_POLES] * (omega * h + 0.5 * slope * h * h)) % TWO_PI


@kernel
def _drive_outputs(s, p, out):
    """torque, i_a, i_b, i_c, theta_e, i_d, i_q, u_d, u_q, i_q_ref (:class:`DriveOutputs`) into ``out``."""
    th = s[_S_THETA]
    i_d, i_q = s[_S_I], s[_S_I + 1]
    ia, ib, ic = phase_currents_1(i_d, i_q, th)
    out[0] = 1.5 * p[_P_POLES] * p[_P_PSI] * i_q
    out[1], out[2], out[3] = ia, ib, ic
    out[4] = th
    out[5], out[6] = i_d, i_q
    out[7], out[8] = s[_S_U], s[_S_U + 1]
    out[9] = s[_S_IQREF]


def _state_view(kind: type, index: int, doc: str) -> property:
    """A read-only property: the state vector's entry ``index`` as ``kind`` (``float``, ``bool``),
    or for ``complex`` the pair at ``index, index + 1`` (real, imaginary)."""
    if kind is complex:
        return property(lambda self: _c(self._s, index), doc=doc)
    return property(lambda self: kind(self._s[index]), doc=doc)


class DpccDriveModel:
    """One drive with its own clock: control instants at ``t0 + k*ts`` regardless of the macro step.

    :meth:`advance` integrates over ``[t, t+h]``; inputs are held over the call. Control instants
    inside ``[t, t+h)`` run in order (the instant at ``t+h`` itself runs in the next call, with the
    inputs of that communication point). When ``h`` is not a multiple of ``ts`` the plant is
    integrated exactly over the partial intervals and the control grid is unchanged.

    ``torque=None`` (default) starts in steady state: at the first control instant the current is
    preset to the speed loop's demand for the inputs of that instant (the road-load feed-forward
    at v_ref, the integrator empty), as if the drive had been running; the first period then
    applies the steady-state voltage. A number (N·m) presets the current to i_q = torque/kt and
    the speed integrator to the matching force instead.
    ``theta_e`` (rad) is the initial electrical angle. ``t0=None`` takes the first ``advance`` time.
    """

    def __init__(
        self,
        params: DriveParams | None = None,
        *,
        t0: float | None = None,
        torque: float | None = None,
        theta_e: float = 0.0,
    ):
        self.p = params if params is not None else DriveParams()
        p = self.p
        torque_preset = torque
        torque = 0.0 if torque is None else float(torque)
        iq0 = torque / p.kt
        if abs(iq0) > p.i_max:
            raise ValueError(f"initial torque {torque} N·m needs |i_q| = {abs(iq0):.1f} A > i_max")
        pv = np.zeros(_N_P)
        for index, value in (
            (_P_RS, p.r_s), (_P_LS, p.l_s), (_P_POLES, p.pole_pairs), (_P_PSI, p.psi_f), (_P_TS, p.ts),
            (_P_UMAX, p.u_max), (_P_ULIM, p.u_margin * p.u_max), (_P_IMAX, p.i_max),
            (_P_SCALE, p.kt / p.wheel_radius), (_P_KP, p.kp_speed), (_P_KI, p.ki_speed),
            (_P_FFM, p.ff_mass), (_P_RF, p.road_force), (_P_RD, p.road_drag), (_P_TAUFF, p.tau_ff),
            (_P_ALPHA, -math.expm1(-p.ts / p.tau_ff)), (_P_RC, p.r_s * p.r_ctrl_factor),
            (_P_LC, p.l_s * p.l_ctrl_factor), (_P_DOB, p.dob_gain), (_P_EULER, p.predictor == "euler"),
            (_P_STEADY, torque_preset is None), (_P_XPRESET, torque / p.wheel_radius),
        ):  # fmt: skip
            pv[index] = value
        st = np.zeros(_N_S)
        st[_S_I + 1] = iq0
        st[_S_IQREF] = iq0
        st[_S_THETA] = theta_e % TWO_PI
        st[_S_KEY] = math.nan  # no discretisation yet
        st[_S_T] = st[_S_T0] = math.nan if t0 is None else t0
        self._s, self._sv = st, view(st)  # the vector (for Python) and what the kernels get
        self._p = view(pv)
        self._out = np.zeros(10)
        self._outv = view(self._out)

    # -- state (views of the state vector) --------------------------------------------------------
    @property
    def t(self) -> float | None:
        """s, the drive's time (None before the first advance without t0)."""
        return None if math.isnan(self._s[_S_T]) else float(self._s[_S_T])

    i = _state_view(complex, _S_I, "A, dq current i_d + j i_q.")
    u_applied = _state_view(complex, _S_U, "V, dq voltage acting now.")
    saturated = _state_view(bool, _S_SAT, "The last command was voltage-limited.")
    d_hat = _state_view(complex, _S_DHAT, "V, estimated voltage disturbance (model error), current loop.")
    x_int = _state_view(float, _S_XINT, "N, speed-PI integrator (force).")
    i_q_ref = _state_view(float, _S_IQREF, "A, q-current reference of the latest control instant.")
    theta_e = _state_view(float, _S_THETA, "rad, electrical angle in [0, 2*pi).")

    # -- stepping -------------------------------------------------------------------------------
    def advance(self, t: float, h: float, v_ref: float, vx: float, omega: float, *, iq_ref=None):
        """Integrate over ``[t, t+h]`` (s) with the inputs held: ``v_ref``, ``vx`` (m/s) and the
        wheel speed ``omega`` (rad/s). ``iq_ref`` (A) bypasses the speed loop (current mode)."""
        if not (h >= 0.0 and math.isfinite(h)):
            raise ValueError(f"step size must be finite and >= 0, got {h!r}")
        for name, value in (("t", t), ("v_ref", v_ref), ("vx", vx), ("omega", omega)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        st = self._s
        tol = 1e-9 * self.p.ts
        if math.isnan(st[_S_T]):
            st[_S_T] = st[_S_T0] = t
        elif abs(t - st[_S_T]) > tol + 1e-12 * abs(t):
            raise ValueError(f"advance from t={t!r} s but the drive is at t={float(st[_S_T])!r} s")
        override = iq_ref is not None
        _drive_advance(
            self._sv, self._p, float(t), float(h), float(v_ref), float(vx), float(omega), override,
            float(iq_ref) if override else 0.0,
        )  # fmt: skip

    # -- outputs --------------------------------------------------------------------------------
    @property
    def torque(self) -> float:
        """N·m, electromagnetic torque 1.5*p*psi_f*i_q."""
        return 1.5 * self.p.pole_pairs * self.p.psi_f * float(self._s[_S_I + 1])

    def outputs_into(self, out: np.ndarray) -> None:
        """The outputs of :class:`DriveOutputs` in its field order into ``out`` (10,), SI units."""
        _drive_outputs(self._sv, self._p, view(out))

    @property
    def outputs(self) -> DriveOutputs:
        """The drive's outputs at the present time."""
        _drive_outputs(self._sv, self._p, self._outv)
        return DriveOutputs(*self._out.tolist())

    @property
    def electrical_power(self) -> float:
        """W, power drawn from the inverter 1.5*(u_d*i_d + u_q*i_q) (negative when regenerating)."""
        return 1.5 * (self.u_applied.conjugate() * self.i).real


def drive_from_parameters(values) -> DpccDriveModel:
    """The drive described by flat parameters, as the ``DpccDrive`` FMU names them
    (:data:`DPCC_DRIVE_PARAMETERS`): every name of :data:`DRIVE_PARAMETERS`, ``start_steady``
    (start in steady state, else from ``torque_init``, N·m) and ``theta_e0`` (rad). The FMU and
    the monolithic reference both build their drive here.
    """
    params = DriveParams(**fields_from_parameters(DPCC_DRIVE_PARAMETERS, values))
    torque = None if values["start_steady"] else float(values["torque_init"])
    return DpccDriveModel(params, torque=torque, theta_e=float(values["theta_e0"]))
