"""FMU ``DpccDrive``: one in-wheel motor drive (PMSM, speed PI, deadbeat predictive current control).

A thin mapping of FMI variables to :class:`fmus.models.drive.DpccDriveModel`; the physics and its
documentation live there. Every output is the drive's state at the communication point, so no
output depends directly on an input (``depends=[]``): the drive breaks algebraic loops.
"""

from __future__ import annotations

from dataclasses import fields

from ..models.drive import DPCC_DRIVE_PARAMETERS, DpccDriveModel, DriveOutputs, drive_from_parameters
from .base import IwmSlave

__all__ = ["DpccDrive"]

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
        self.declare_parameters(DPCC_DRIVE_PARAMETERS)
        self.declare("v_ref", "input", "m/s", "Reference vehicle speed", start=0.0)
        self.declare("vx", "input", "m/s", "Vehicle longitudinal speed", start=0.0)
        self.declare("omega", "input", "rad/s", "Wheel (= rotor) mechanical angular speed", start=0.0)
        for name, (unit, text) in OUTPUTS.items():
            self.declare(name, "output", unit, text, depends=[])

    def build_model(self) -> DpccDriveModel:
        return drive_from_parameters(self.parameter_values(DPCC_DRIVE_PARAMETERS))

    def update_outputs(self):
        model = self.model_for_outputs()
        if model is None:
            return
        model.outputs_into(self.real_view(OUTPUTS))

    def step(self, current_time, step_size):
        self.model.advance(current_time, step_size, self.v_ref, self.vx, self.omega)
