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

import numpy as np

from .road import RoadProfile, RoadSpec, road_from_parameters, road_to_parameters
from .scenario import Scenario, scenario_from_parameters, scenario_to_parameters
from .tyre import MagicFormula, rolling_resistance_moment, transient_slip_rates, tyre_forces
from .vertical import (
    COORDINATES,
    CORNERS,
    STATES,
    VerticalParams,
    contact_force,
    corner_heights,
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
    "STATE_NAMES",
    "rcf",
    "no_uef",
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


def rcf(phi, phi_dd, a_y, z_c, p: VerticalParams):
    """Rollover critical factor (paper eqs. 26-27 as reconstructed in docs/model.md).

    The per-unit-mass roll-moment margin about the outer wheels,
    ``R = g (T_f + T_r)/4 - |g h_rc phi + (h_c + z_c) a_y + (I_x/m_c) phi''|``, normalised by its
    value at rest ``R_max = g (T_f + T_r)/4``: ``RCF = 1/(0.5 R/R_max + 0.5) - 1``. 0 at rest, 1 when
    the inner wheels lift (R = 0), larger is closer to rollover. Units: rad, rad/s^2, m/s^2, m.
    """
    r_max = p.g * (p.T_f + p.T_r) / 4.0
    overturn = abs(p.g * p.h_rc * phi + (p.h_c + z_c) * a_y + p.I_x / p.m_c * phi_dd)
    den = max(0.5 * (r_max - overturn) / r_max + 0.5, 1e-6)  # finite even far past rollover
    return 1.0 / den - 1.0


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
        self._cx, self._cy = float(ba[i_th, 0]), float(ba[i_ph, 1])  # -m_c h_pc, +m_c h_rc
        self._Iy, self._Ix = v.I_y, v.I_x
        self._den_th = v.I_y - self._cx**2 / self._m
        self._den_ph = v.I_x - self._cy**2 / self._m
        self._u = np.zeros(15)  # forcing [f_act, f_stator_rotor, f_tyre, F_X, F_yf, F_yr]
        self._cos = np.ones(4)  # cos and sin of the wheel steer angles (rear stay 1, 0)
        self._sin = np.zeros(4)
        self._diag: dict = {}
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

    def derivatives(self, t, x, torque, f_act, uef, delta=None, store: bool = False) -> np.ndarray:
        """dx/dt at (t, x) with inputs held: torque (N m), f_act (N), uef(t, ecc) -> N on the stator.

        ``delta`` (rad) overrides the scenario's steer. With ``store`` the intermediate signals are
        kept for :meth:`outputs`.
        """
        vp = self._vp
        sc = x[_SCALARS].tolist()
        vx, vy, r, s, psi = sc[0], sc[1], sc[2], sc[3], sc[4]
        th, ph, dth, dph = float(x[_TH]), float(x[_PH]), float(x[_DTH]), float(x[_DPH])
        if delta is None:
            delta = self._steer(t)
        zs, zr = x[_ZS], x[_ZR]
        zg, _ = self.road.corner_heights(s, self._wheelbase)

        # vertical forces: UEF (with the master's coupling law), contact, unilateral tyre
        ecc = zs - zr
        f_sr = np.asarray(uef(t, ecc), dtype=float)
        gap = self.params.gap
        el = ecc.tolist()  # scalar test: cheaper than two numpy reductions on 4 values
        if max(el) > gap or min(el) < -gap:
            fc, _ = contact_force(
                ecc, x[_VZS] - x[_VZR], gap, self.params.contact_stiffness, self.params.contact_damping
            )
            f_sr = f_sr + fc
        f_t = np.maximum(vp.k_t * (zg - zr), -self._f0)
        fz = self._f0 + f_t

        # tyres in the wheel frames, forces in the vehicle frame
        vxw = vx - r * self._yi  # hub velocities in the vehicle frame
        vyw = vy + r * self._xi
        if delta != 0.0:  # front wheels: into the wheel frame
            cos, sin = self._cos, self._sin
            cos[0] = cos[1] = math.cos(delta)
            sin[0] = sin[1] = math.sin(delta)
            vxw, vyw = cos * vxw + sin * vyw, cos * vyw - sin * vxw
        kap, alp, om = x[_KAP], x[_ALP], x[_OM]
        dkap, dalp = transient_slip_rates(kap, alp, vxw, vyw, om, self._R, self._mf)
        fx, fy = tyre_forces(kap, alp, fz, self._mf)
        if delta != 0.0:  # forces back into the vehicle frame
            fxb, fyb = cos * fx - sin * fy, sin * fx + cos * fy
        else:
            fxb, fyb = fx, fy
        fxl, fyl = fxb.tolist(), fyb.tolist()
        f_x_sum = fxl[0] + fxl[1] + fxl[2] + fxl[3]
        f_yf = fyl[0] + fyl[1]
        f_yr = fyl[2] + fyl[3]
        xa, xb, ya, yb = self._axle_geometry
        mz = xa * f_yf + xb * f_yr - ya * (fxl[0] - fxl[1]) - yb * (fxl[2] - fxl[3])
        f_air = self._half_rho_cda * vx * abs(vx)
        m_rr = rolling_resistance_moment(fz, om, self._R, self._mf)
        dom = (torque - fx * self._R - m_rr) / self._Iw

        # vertical accelerations (without the a_x, a_y terms)
        u = self._u
        u[0:4] = f_act
        u[4:8] = f_sr
        u[8:12] = f_t
        u[12], u[13], u[14] = f_x_sum, f_yf, f_yr
        acc = self._aqv @ x[0:22] + self._bf @ u

        # planar motion with the pitch/roll coupling solved in closed form
        m, mc = self._m, vp.m_c
        dr = mz / vp.I_z
        fx_star = f_x_sum - f_air - mc * (2.0 * r * vp.h_rc * dph + dr * vp.h_rc * ph - r * r * vp.h_pc * th)
        f_y_sum = f_yf + f_yr
        fy_star = f_y_sum - mc * (2.0 * r * vp.h_pc * dth + dr * vp.h_pc * th + r * r * vp.h_rc * ph)
        thdd = (self._Iy * acc[_TH] + self._cx * fx_star / m) / self._den_th
        phdd = (self._Ix * acc[_PH] + self._cy * fy_star / m) / self._den_ph
        a_x = (fx_star + self._cx * thdd) / m
        a_y = (fy_star + self._cy * phdd) / m
        acc[_TH] = thdd
        acc[_PH] = phdd

        d = np.empty(_N)
        d[_Q] = x[_V]
        d[_V] = acc
        d[_OM] = dom
        d[_KAP] = dkap
        d[_ALP] = dalp
        cpsi, spsi = math.cos(psi), math.sin(psi)
        d[_SCALARS] = (a_x + r * vy, a_y - r * vx, dr, vx, r, vx * cpsi - vy * spsi, vx * spsi + vy * cpsi)
        if store:
            self._diag = dict(
                zg=zg,
                f_t=f_t,
                fz=fz,
                fx=fx,
                fy=fy,
                acc=acc.copy(),
                ax_cg=(f_x_sum - f_air) / m,
                ay_cg=f_y_sum / m,
                a_x=a_x,
                a_y=a_y,
                f_ground=(f_x_sum, f_yf, f_yr),
                f_stator_rotor=f_sr,
                delta=delta,
            )
        return d

    def diagnostics(self) -> dict:
        """Intermediate signals of the last ``derivatives(..., store=True)`` call: road heights
        ``zg``, dynamic tyre forces ``f_t``, loads ``fz``, tyre forces ``fx``, ``fy`` (wheel frames),
        vertical accelerations ``acc`` (layout order), ``ax_cg``, ``ay_cg``, the frame
        accelerations ``a_x``, ``a_y``, ``f_ground`` = (F_X, F_yf, F_yr), the stator-rotor force
        ``f_stator_rotor`` (UEF + contact) and the steer ``delta`` (SI units)."""
        return dict(self._diag)

    # -- integration ----------------------------------------------------------------------------
    def advance(self, t: float, h: float, torque, f_act, uef=None):
        """Integrate over [t, t + h] with the inputs held: torque[4] (N m), f_act[4] (N).

        ``uef(t, ecc[4]) -> force on the stator[4]`` (N) is evaluated at every RK4 stage
        (default: none). The step is split into ``ceil(h / h_max)`` equal RK4 sub-steps, so any
        h works and the result does not depend on how [0, T] is cut into macro steps beyond that.
        """
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"step must be positive and finite, got {h!r}")
        if abs(t - self.t) > 0.5 * self.params.h_max:
            raise ValueError(f"advance from t={t!r} s but the vehicle is at t={self.t!r} s")
        uef = no_uef if uef is None else uef
        torque = np.array(torque, dtype=float).reshape(4)
        f_act = np.array(f_act, dtype=float).reshape(4)
        if not (np.all(np.isfinite(torque)) and np.all(np.isfinite(f_act))):
            raise ValueError("torque and f_act must be finite")
        n = max(1, math.ceil(h / self.params.h_max - 1e-9))
        dt = h / n
        x = self.x
        gap = self.params.gap
        seen = np.zeros(4, dtype=bool)
        f = self.derivatives
        for k in range(n):
            tk = t + k * dt
            if self._steered:
                d0, d1, d2 = self._steer(tk), self._steer(tk + 0.5 * dt), self._steer(tk + dt)
            else:
                d0 = d1 = d2 = 0.0
            k1 = f(tk, x, torque, f_act, uef, d0)
            k2 = f(tk + 0.5 * dt, x + (0.5 * dt) * k1, torque, f_act, uef, d1)
            k3 = f(tk + 0.5 * dt, x + (0.5 * dt) * k2, torque, f_act, uef, d1)
            k4 = f(tk + dt, x + dt * k3, torque, f_act, uef, d2)
            x = x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            seen |= np.abs(x[_ZS] - x[_ZR]) >= gap
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"vehicle state became non-finite in [{t!r}, {t + h!r}] s")
        self._check_validity(x, t + h)
        self.x = x
        self.t = t + h
        self._contact_seen = seen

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
        sd = corner_heights(x[_ZC], x[_TH], x[_PH], self._vp) - x[_ZS]
        i = int(np.argmax(np.abs(sd)))
        if abs(sd[i]) > MAX_SUSPENSION_DEFLECTION:
            raise FloatingPointError(
                f"vehicle left the model's range at t={t:.6g} s: suspension deflection "
                f"{sd[i]:.3g} m at {CORNERS[i]} (≤ {MAX_SUSPENSION_DEFLECTION} m: linear springs, no "
                "bump stops)"
            )

    # -- outputs --------------------------------------------------------------------------------
    def outputs(self, f_act=None, uef=None) -> VehicleOutputs:
        """Every reported signal from the current state and inputs (only ``az`` and ``rcf`` depend
        on the inputs, through f_act[4], N)."""
        f_act = np.zeros(4) if f_act is None else np.array(f_act, dtype=float).reshape(4)
        x = self.x
        self.derivatives(self.t, x, np.zeros(4), f_act, no_uef if uef is None else uef, store=True)
        dg = self._diag
        vp = self._vp
        zb = corner_heights(x[_ZC], x[_TH], x[_PH], vp)
        ecc = x[_ZS] - x[_ZR]
        vx, vy = float(x[_VX]), float(x[_VY])
        return VehicleOutputs(
            t=self.t,
            ecc=ecc,
            omega=x[_OM].copy(),
            v_ref=float(self.scenario.speed(self.t)),
            vx=vx,
            vy=vy,
            az=float(dg["acc"][_ZC]),
            ax=float(dg["ax_cg"]),
            ay=float(dg["ay_cg"]),
            susp_defl=zb - x[_ZS],
            tire_load=dg["f_t"].copy(),
            roll=float(x[_PH]),
            pitch=float(x[_TH]),
            roll_rate=float(x[_DPH]),
            pitch_rate=float(x[_DTH]),
            yaw_rate=float(x[_R]),
            sideslip=math.atan2(vy, abs(vx)),
            rcf=rcf(float(x[_PH]), float(dg["acc"][_PH]), float(dg["ay_cg"]), float(x[_ZC]), vp),
            contact=(self._contact_seen | (np.abs(ecc) >= self.params.gap)).astype(float),
            zc=float(x[_ZC]),
            vzc=float(x[_VZC]),
            zs=x[_ZS].copy(),
            vzs=x[_VZS].copy(),
            zr=x[_ZR].copy(),
            vzr=x[_VZR].copy(),
            zg=np.asarray(dg["zg"], dtype=float).copy(),
            steer=float(dg["delta"]),
            distance=float(x[_S]),
        )


# -- construction from flat parameters (the FMU's parameter names) --------------------------------
VERTICAL_PARAMETERS = (
    "m_c", "m_s", "m_r", "I_x", "I_y", "I_z", "k_s_front", "k_s_rear", "c_s_front", "c_s_rear",
    "k_r", "k_t", "T_f", "T_r", "a", "b", "h_pc", "h_rc", "h_c", "g",
)  # fmt: skip
VEHICLE_PARAMETERS = tuple(f.name for f in fields(VehicleParams) if f.name not in ("vertical", "tyre"))
_ROAD_PARAMETERS = tuple(road_to_parameters(RoadSpec()))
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
    road = RoadProfile(road_from_parameters({n: g(n) for n in _ROAD_PARAMETERS}))
    scenario = scenario_from_parameters({n: g(n) for n in _SCENARIO_PARAMETERS})
    return Vehicle(params, road, scenario)
