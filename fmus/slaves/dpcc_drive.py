"""FMU ``DpccDrive``: one in-wheel motor drive (PMSM, speed PI, deadbeat predictive current control).

A thin mapping of FMI variables to :class:`fmus.models.drive.DpccDriveModel`; the physics and its
documentation live there. Every output is the drive's state at the communication point, so no
output depends directly on an input (``depends=[]``): the drive breaks algebraic loops.
"""

from __future__ import annotations

from dataclasses import fields

from ..models.drive import DRIVE_PARAMETERS, DpccDriveModel, DriveOutputs, DriveParams, drive_from_parameters
from .base import IwmSlave

__all__ = ["DpccDrive"]

# DriveParams field -> (unit, description); 'predictor' stays at its default ('exact')
PARAMETERS: dict[str, tuple[str | None, str]] = {
    "r_s": ("Ohm", "Stator phase resistance (Table A2)"),
    "l_s": ("H", "Stator inductance L_d = L_q (Table A2 self-inductance)"),
    "pole_pairs": (None, "Number of pole pairs p (dimensionless; 51-slot/46-pole motor)"),
    "psi_f": ("Wb", "PM flux-linkage amplitude per phase; default from the Table A1 geometry (motor.py)"),
    "ts": ("s", "Control period of the speed and current loops (sampling and PWM period)"),
    "v_dc": ("V", "DC-bus voltage; |u_dq| <= v_dc/sqrt(3) (circle inscribed in the SVPWM hexagon)"),
    "i_max": ("A", "Current limit on |i_dq| (phase peak)"),
    "u_margin": ("1", "Share of the voltage limit the steady-state current reference may use"),
    "wheel_radius": ("m", "Wheel radius converting the speed loop's force demand to torque"),
    "kp_speed": ("N.s/m", "Speed-PI proportional gain (tyre force per m/s of speed error)"),
    "ki_speed": ("N/m", "Speed-PI integral gain (tyre force per m of integrated speed error)"),
    "ff_mass": ("kg", "Feed-forward mass: force demand += ff_mass * filtered d(v_ref)/dt"),
    "road_force": ("N", "Rolling-resistance feed-forward per wheel (smooth sign of v_ref)"),
    "road_drag": (
        "N.s2/m2",
        "Aerodynamic-drag feed-forward per wheel: force demand += road_drag*v_ref*|v_ref|",
    ),
    "tau_ff": ("s", "Time constant of the filter that differentiates v_ref for the feed-forward"),
    "dob_gain": ("1", "Gain of the current loop's voltage-disturbance observer, 0..1 (0: plain deadbeat)"),
    "l_ctrl_factor": ("1", "Controller's inductance estimate relative to l_s (robustness studies)"),
    "r_ctrl_factor": ("1", "Controller's resistance estimate relative to r_s (robustness studies)"),
}

OUTPUTS: dict[str, tuple[str, str]] = {
    "torque": ("N.m", "Electromagnetic torque on the rotor, 1.5*p*psi_f*i_q (positive drives forward)"),
    "i_a": ("A", "Phase a current (inverse amplitude-invariant Park transform)"),
    "i_b": ("A", "Phase b current"),
    "i_c": ("A", "Phase c current"),
    "theta_e": ("rad", "Electrical angle p*theta_m of the rotor d-axis from phase a, in [0, 2*pi)"),
    "i_d": ("A", "d-axis current"),
    "i_q": ("A", "q-axis current"),
    "u_d": ("V", "d-axis voltage applied over the control period up to this point (0 before any)"),
    "u_q": ("V", "q-axis voltage applied over the control period up to this point (0 before any)"),
    "i_q_ref": ("A", "q-current reference of the latest control instant (speed-loop output)"),
}


if set(PARAMETERS) != set(DRIVE_PARAMETERS):
    raise ImportError("DpccDrive's parameter table disagrees with fmus.models.drive's names")
if tuple(OUTPUTS) != tuple(f.name for f in fields(DriveOutputs)):
    raise ImportError("DpccDrive's outputs disagree with fmus.models.drive.DriveOutputs")


class DpccDrive(IwmSlave):
    """FMI 2.0 co-simulation slave of one in-wheel motor drive."""

    model_name = "DpccDrive"
    model_description = (
        "In-wheel PMSM drive: speed PI on v_ref - vx, deadbeat predictive current control with "
        "delay compensation, average-value inverter with SVPWM voltage limit, exact dq plant"
    )
    default_stop = 1.0
    default_step = 1e-3

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = DriveParams()  # psi_f from motor.flux_linkage()
        for name, (unit, text) in PARAMETERS.items():
            kind = "Integer" if name == "pole_pairs" else "Real"
            self.declare(name, "parameter", unit, text, start=getattr(defaults, name), kind=kind)
        self.declare(
            "start_steady",
            "parameter",
            None,
            "Start in steady state: preset the current to the speed loop's first demand",
            start=True,
            kind="Boolean",
        )
        self.declare(
            "torque_init",
            "parameter",
            "N.m",
            "Initial torque presetting i_q and the speed integrator (when start_steady is false)",
            start=0.0,
        )
        self.declare("theta_e0", "parameter", "rad", "Initial electrical angle", start=0.0)
        self.declare("v_ref", "input", "m/s", "Reference vehicle speed", start=0.0)
        self.declare("vx", "input", "m/s", "Vehicle longitudinal speed", start=0.0)
        self.declare("omega", "input", "rad/s", "Wheel (= rotor) mechanical angular speed", start=0.0)
        for name, (unit, text) in OUTPUTS.items():
            self.declare(name, "output", unit, text, depends=[])

    def build_model(self) -> DpccDriveModel:
        names = (*PARAMETERS, "start_steady", "torque_init", "theta_e0")
        return drive_from_parameters({name: getattr(self, name) for name in names})

    def update_outputs(self):
        model = self.model_for_outputs()
        if model is None:
            return
        model.outputs_into(self.real_view(OUTPUTS))

    def step(self, current_time, step_size):
        self.model.advance(current_time, step_size, self.v_ref, self.vx, self.omega)
