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

The compiled kernels and the state layout are :mod:`fmus.models.vehicle_kernels`; the parameters
and the VehicleRoad FMU's table :mod:`fmus.models.vehicle_params` (their names stay importable
from here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .jit import view
from .params import as_tuple, fields_from_parameters
from .road import ROAD_PARAMETERS, RoadProfile, RoadSpec, road_from_parameters
from .scenario import SCENARIO_PARAMETERS, Scenario, interp1, scenario_from_parameters
from .tyre import MagicFormula
from .vehicle_kernels import (  # the layout and kernels the Vehicle drives
    _BAD_INPUT,
    _BEYOND_ROAD,
    _C_CC,
    _C_CX,
    _C_CY,
    _C_DPH,
    _C_DRAG,
    _C_DTH,
    _C_G,
    _C_GAP,
    _C_HC,
    _C_HPC,
    _C_HRC,
    _C_INVH,
    _C_IW,
    _C_IX,
    _C_IY,
    _C_IZ,
    _C_KC,
    _C_LAST,
    _C_LENGTH,
    _C_M,
    _C_MC,
    _C_R,
    _C_TRACKS,
    _C_WB,
    _C_XA,
    _C_XB,
    _C_YA,
    _C_YB,
    _CORNER_OUTPUTS,
    _D_ACC,
    _D_AX,
    _D_AXCG,
    _D_AY,
    _D_AYCG,
    _D_DELTA,
    _D_FG,
    _D_FSR,
    _D_FT,
    _D_FX,
    _D_FY,
    _D_FZ,
    _D_ZG,
    _DIVERGED,
    _DMPC_INDEX,
    _M_LPH,
    _M_LTH,
    _N,
    _N_C,
    _N_D,
    _NOT_FINITE,
    _O_SCALAR,
    _O_VREF,
    _OK,
    _OM,
    _OUT_OF_RANGE,
    _PERM,
    _PH,
    _SCALAR_OUTPUTS,
    _TH,
    _TYRE_INPUT,
    _VX,
    _ZC,
    _ZR,
    _ZS,
    MAX_BODY_ANGLE,
    MAX_SUSPENSION_DEFLECTION,
    OUTPUT_NAMES,
    STATE_NAMES,
    _advance,
    _outputs,
    _rcf,
    _rhs,
    _rk4_update,
    _stage,
)
from .vehicle_params import (
    TRACK_SPACING_OF_THE_VEHICLE,
    VEHICLE_FIELDS,
    VEHICLE_PARAMETERS,
    VEHICLE_ROAD_PARAMETERS,
    VERTICAL_PARAMETERS,
    VehicleParams,
)
from .vertical import COORDINATES, CORNERS, VerticalParams, corner_height, static_loads, vertical_matrices

__all__ = [
    "VehicleParams",
    "VehicleOutputs",
    "Vehicle",
    "vehicle_from_parameters",
    "VEHICLE_ROAD_PARAMETERS",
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
def vehicle_from_parameters(values) -> Vehicle:
    """The :class:`Vehicle` described by flat parameters, as the ``VehicleRoad`` FMU names them.

    ``values`` maps every parameter of :data:`VEHICLE_ROAD_PARAMETERS` the model reads (all but
    ``uef_linearisation``) to a value in SI units: the vertical model's (Table A3; ``k_s_front``
    etc. for the axle pairs), ``tyre_<field>`` for every :class:`MagicFormula` field, the rest of
    :class:`VehicleParams`, the road's (:func:`road_to_parameters`) and the scenario's
    (:func:`scenario_to_parameters`). The FMU and the monolithic reference both build their
    vehicle here. Raises KeyError naming a missing parameter.
    """
    kw = fields_from_parameters(VEHICLE_FIELDS, values)
    vertical = kw.pop("vertical")
    for name in ("k_s", "c_s"):
        vertical[name] = as_tuple(vertical[name], len(CORNERS))
    vertical = VerticalParams(**vertical)
    params = VehicleParams(vertical=vertical, tyre=MagicFormula(**kw.pop("tyre")), **kw)
    road_values = {n: values[n] for n in ROAD_PARAMETERS}
    if road_values["road_track_spacing"] == TRACK_SPACING_OF_THE_VEHICLE:
        road_values["road_track_spacing"] = 0.5 * (vertical.T_f + vertical.T_r)
    road = RoadProfile(road_from_parameters(road_values))
    scenario = scenario_from_parameters({n: values[n] for n in SCENARIO_PARAMETERS})
    return Vehicle(params, road, scenario)
