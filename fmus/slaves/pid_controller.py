"""PidController FMU: modal PID baseline of the active suspension (fmus/models/pid.py).

Same connectors as DmpcController, so an SSP swaps the two by changing the component's source.
Sampled at ``period`` inside ``doStep`` and held: no direct feedthrough.
"""

from __future__ import annotations

from ..models.pid import PID_CONTROLLER_PARAMETERS, controller_from_parameters
from .controller import ControllerSlave

__all__ = ["PidController"]


class PidController(ControllerSlave):
    model_name = "PidController"
    model_description = (
        "Modal PID (heave, pitch, roll) baseline of the active suspension, sampled at its own period"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_parameters(PID_CONTROLLER_PARAMETERS)
        self.declare_connectors()

    def build_model(self):
        return controller_from_parameters(self.parameter_values(PID_CONTROLLER_PARAMETERS))
