"""Parameters of one in-wheel motor drive (:class:`DriveParams`) and the DpccDrive FMU's table.

:data:`DPCC_DRIVE_PARAMETERS` is the one table of the ``DpccDrive`` FMU: every
:class:`DriveParams` field but ``predictor``, then the initial state its builder
(:func:`fmus.models.drive.drive_from_parameters`) reads itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .airgap import flux_linkage
from .motor import MotorGeometry
from .params import NON_NEGATIVE, POSITIVE, Bounds, Param, Rule, check_fields, table

__all__ = [
    "DPCC_DRIVE_PARAMETERS",
    "DRIVE_PARAMETERS",
    "QUARTER_MASS",
    "DriveParams",
    "speed_pi_gains",
]

QUARTER_MASS = 878.0 / 4  # kg: Table A3, 720 + 4*(17 + 22.5), shared by four driven wheels


def speed_pi_gains(mass: float, omega_n: float, zeta: float = 1.0) -> tuple[float, float]:
    """Speed-PI gains (kp in N·s/m, ki in N/m) placing the poles of ``mass*dv/dt = F`` with
    ``F = kp*e + ki*∫e`` at natural frequency ``omega_n`` (rad/s) and damping ``zeta``:
    ``mass*s**2 + kp*s + ki = 0``. ``mass`` in kg (the share of the vehicle one drive moves)."""
    if not (mass > 0 and omega_n > 0 and zeta > 0):
        raise ValueError(f"mass, omega_n and zeta must be positive, got {mass}, {omega_n}, {zeta}")
    return 2.0 * zeta * omega_n * mass, omega_n**2 * mass


_KP, _KI = speed_pi_gains(QUARTER_MASS, 3.0, 1.0)


def _road_load_defaults() -> tuple[float, float]:
    """Per-wheel road load of the default vehicle: rolling resistance f_r·m·g/4 (N) and the drag
    coefficient ρ·Cd·A/8 (N·s²/m²), from the vehicle model's own defaults (one source)."""
    from .vehicle_params import VehicleParams

    v = VehicleParams()
    return (
        v.tyre.rolling_resistance * v.vertical.m_total * v.vertical.g / 4.0,
        0.5 * v.air_density * v.drag_area / 4.0,
    )


_ROAD_FORCE, _ROAD_DRAG = _road_load_defaults()


_POS, _NONNEG = Rule(POSITIVE), Rule(NON_NEGATIVE)
_DRIVE_RULES = {
    "r_s": _POS, "l_s": _POS, "pole_pairs": Rule(Bounds(1.0), integer=True, whole=True), "psi_f": _POS,
    "ts": _POS, "v_dc": _POS, "i_max": _POS, "u_margin": Rule(Bounds(0.0, 1.0, lo_open=True)),
    "wheel_radius": _POS, "kp_speed": _NONNEG, "ki_speed": _NONNEG, "ff_mass": _NONNEG,
    "road_force": _NONNEG, "road_drag": _NONNEG, "tau_ff": _POS, "l_ctrl_factor": _POS,
    "r_ctrl_factor": _POS,
    # stable with ±30 % L/R errors up to 1; unstable at 1.3 (L 30 % low)
    "dob_gain": Rule(Bounds(0.0, 1.0)),
}  # fmt: skip


@dataclass(frozen=True)
class DriveParams:
    """Parameters of one in-wheel motor drive (SI units; see docs/parameters.md).

    ``psi_f=None`` takes the flux linkage from :func:`fmus.models.uef.flux_linkage` (Table A1's
    geometry and winding), so the drive and the UEF model share one value.
    """

    r_s: float = 0.3  # Ohm, stator phase resistance (Table A2)
    l_s: float = 29e-6  # H, L_d = L_q (Table A2 "self-inductance")
    pole_pairs: int = MotorGeometry().pole_pairs  # 23: "51-slot/23-pole" is 23 pole pairs
    psi_f: float | None = None  # Wb, PM flux-linkage amplitude per phase (None: uef.flux_linkage())
    ts: float = 1e-4  # s, control (and sampling) period of the current and speed loops
    v_dc: float = 250.0  # V, DC-bus voltage (chosen; Table A2's 72 V cannot reach 20 m/s)
    i_max: float = 80.0  # A, current limit on |i_dq| (phase peak)
    u_margin: float = 0.95  # 1, share of the voltage limit the steady-state current reference may use
    wheel_radius: float = 0.3  # m, converts the force demand to torque
    kp_speed: float = _KP  # N·s/m, speed-PI proportional gain (force per speed error)
    ki_speed: float = _KI  # N/m, speed-PI integral gain
    ff_mass: float = QUARTER_MASS  # kg, feed-forward mass times reference acceleration
    road_force: float = _ROAD_FORCE  # N, feed-forward of the rolling resistance per wheel
    road_drag: float = _ROAD_DRAG  # N·s²/m², feed-forward of the aerodynamic drag per wheel
    tau_ff: float = 0.1  # s, time constant of the reference-derivative filter
    l_ctrl_factor: float = 1.0  # 1, controller's inductance estimate / l_s (robustness studies)
    r_ctrl_factor: float = 1.0  # 1, controller's resistance estimate / r_s
    dob_gain: float = 0.5  # 1, gain of the voltage-disturbance observer (0: plain deadbeat, eq. 16)
    predictor: str = "exact"  # 'exact' (ZOH) or 'euler' (the paper's eq. 16) current predictor

    def __post_init__(self):
        if self.psi_f is None:
            object.__setattr__(self, "psi_f", float(flux_linkage()))
        check_fields(self, _DRIVE_RULES)
        if self.predictor not in ("exact", "euler"):
            raise ValueError(f"predictor must be 'exact' or 'euler', got {self.predictor!r}")

    @property
    def u_max(self) -> float:
        """V, largest |u_dq| (phase peak): circle inscribed in the SVPWM hexagon, v_dc/sqrt(3)."""
        return self.v_dc / math.sqrt(3.0)

    @property
    def kt(self) -> float:
        """N·m/A, torque constant 1.5*p*psi_f (id = 0, L_d = L_q)."""
        return 1.5 * self.pole_pairs * self.psi_f


_P = DriveParams()  # psi_f from uef.flux_linkage()


def _param(name: str, kind: str, unit: str | None, text: str, default=None) -> Param:
    """A DpccDrive parameter: a :class:`DriveParams` field at its default, or (``default`` given)
    one :func:`drive_from_parameters` reads itself."""
    if default is not None:
        return Param(name, None, kind, unit, text, default)
    return Param(name, name, kind, unit, text, getattr(_P, name), _DRIVE_RULES[name].bounds)


#: The one parameter table of the DpccDrive FMU ('predictor' stays at its default, 'exact').
DPCC_DRIVE_PARAMETERS = table(
    _param("r_s", "Real", "Ohm", "Stator phase resistance (Table A2)"),
    _param("l_s", "Real", "H", "Stator inductance L_d = L_q (Table A2 self-inductance)"),
    _param("pole_pairs", "Integer", None, "Number of pole pairs p (dimensionless; 51-slot/46-pole motor)"),
    _param(
        "psi_f",
        "Real",
        "Wb",
        "PM flux-linkage amplitude per phase; default from the Table A1 geometry (motor.py)",
    ),
    _param("ts", "Real", "s", "Control period of the speed and current loops (sampling and PWM period)"),
    _param(
        "v_dc", "Real", "V", "DC-bus voltage; |u_dq| <= v_dc/sqrt(3) (circle inscribed in the SVPWM hexagon)"
    ),
    _param("i_max", "Real", "A", "Current limit on |i_dq| (phase peak)"),
    _param("u_margin", "Real", "1", "Share of the voltage limit the steady-state current reference may use"),
    _param("wheel_radius", "Real", "m", "Wheel radius converting the speed loop's force demand to torque"),
    _param("kp_speed", "Real", "N.s/m", "Speed-PI proportional gain (tyre force per m/s of speed error)"),
    _param("ki_speed", "Real", "N/m", "Speed-PI integral gain (tyre force per m of integrated speed error)"),
    _param("ff_mass", "Real", "kg", "Feed-forward mass: force demand += ff_mass * filtered d(v_ref)/dt"),
    _param("road_force", "Real", "N", "Rolling-resistance feed-forward per wheel (smooth sign of v_ref)"),
    _param(
        "road_drag",
        "Real",
        "N.s2/m2",
        "Aerodynamic-drag feed-forward per wheel: force demand += road_drag*v_ref*|v_ref|",
    ),
    _param(
        "tau_ff", "Real", "s", "Time constant of the filter that differentiates v_ref for the feed-forward"
    ),
    _param(
        "dob_gain",
        "Real",
        "1",
        "Gain of the current loop's voltage-disturbance observer, 0..1 (0: plain deadbeat)",
    ),
    _param(
        "l_ctrl_factor", "Real", "1", "Controller's inductance estimate relative to l_s (robustness studies)"
    ),
    _param(
        "r_ctrl_factor", "Real", "1", "Controller's resistance estimate relative to r_s (robustness studies)"
    ),
    _param(
        "start_steady",
        "Boolean",
        None,
        "Start in steady state: preset the current to the speed loop's first demand",
        True,
    ),
    _param(
        "torque_init",
        "Real",
        "N.m",
        "Initial torque presetting i_q and the speed integrator (when start_steady is false)",
        0.0,
    ),
    _param("theta_e0", "Real", "rad", "Initial electrical angle", 0.0),
)
#: The DriveParams fields among the FMU's parameters.
DRIVE_PARAMETERS = tuple(name for name, p in DPCC_DRIVE_PARAMETERS.items() if p.field is not None)
