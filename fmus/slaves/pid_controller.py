"""PidController FMU: modal PID baseline of the active suspension (fmus/models/pid.py).

Same connectors as DmpcController, so an SSP swaps the two by changing the component's source.
Sampled at ``period`` inside ``doStep`` and held: no direct feedthrough.
"""

from __future__ import annotations

from ..models.pid import PidParams, controller_from_parameters
from .controller import ControllerSlave

_D = PidParams()
_MODES = {  # mode: units of kp, ki, kd
    "heave": ("N/m", "N/(m.s)", "N.s/m"),
    "pitch": ("N.m/rad", "N.m/(rad.s)", "N.m.s/rad"),
    "roll": ("N.m/rad", "N.m/(rad.s)", "N.m.s/rad"),
}


class PidController(ControllerSlave):
    model_name = "PidController"
    model_description = (
        "Modal PID (heave, pitch, roll) baseline of the active suspension, sampled at its own period"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for mode, (up, ui, ud) in _MODES.items():
            kp, ki, kd = getattr(_D, mode)
            self.declare(f"kp_{mode}", "parameter", up, f"Proportional gain, {mode}", start=kp)
            self.declare(f"ki_{mode}", "parameter", ui, f"Integral gain, {mode}", start=ki)
            self.declare(
                f"kd_{mode}", "parameter", ud, f"Derivative gain (on the measured rate), {mode}", start=kd
            )
        self.declare(
            "period", "parameter", "s", "Control period (sample-and-hold inside doStep)", start=_D.period
        )
        self.declare("u_max", "parameter", "N", "Actuator force limit |f_act| <= u_max", start=_D.u_max)
        self.declare(
            "tracking_time", "parameter", "s", "Anti-windup back-calculation time", start=_D.tracking_time
        )
        self.declare_connectors()

    def build_model(self):
        names = [f"{k}_{m}" for m in _MODES for k in ("kp", "ki", "kd")]
        names += ["period", "u_max", "tracking_time"]
        return controller_from_parameters({n: getattr(self, n) for n in names})
