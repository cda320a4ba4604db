"""DmpcController FMU: the distributed MPC of the active suspension (fmus/models/dmpc.py).

A thin mapping: parameters -> :class:`DmpcParams`, inputs -> :class:`Measurement`, the sampled
law -> outputs. The controller samples at its own ``period`` inside ``doStep`` from the inputs at
the step's start and holds its forces; they appear at the end of the step, so no output depends
directly on an input (``depends=[]``).
"""

from __future__ import annotations

from ..models.dmpc import DMPC_PARAMETERS, controller_from_parameters, dmpc_parameter_defaults
from .controller import ControllerSlave

# FMI parameter -> (unit, description); the mapping to DmpcParams is fmus.models.dmpc's
_PARAMS: dict[str, tuple[str | None, str]] = {
    "period": ("s", "Control period (sample-and-hold inside doStep)"),
    "horizon": (None, "Prediction horizon N (steps of one period)"),
    "q_acc": ("1", "Weight Q5 on normalised body acceleration"),
    "q_pitch": ("1", "Weight Q5 on normalised pitch angle"),
    "q_roll": ("1", "Weight Q5 on normalised roll angle"),
    "q_sd": ("1", "Weight Qi on normalised suspension deflection"),
    "q_re": ("1", "Weight Qi on normalised relative eccentricity"),
    "q_td": ("1", "Weight Qi on normalised tyre deflection"),
    "r_force": ("1", "Weight Ri on the normalised actuator force"),
    "omega_corner": ("1", "Subsystem weight of each suspension (omega_i)"),
    "omega_body": ("1", "Subsystem weight of the body (omega_5)"),
    "ref_acc": ("m/s2", "Normalising scale of body acceleration"),
    "ref_pitch": ("rad", "Normalising scale of pitch"),
    "ref_roll": ("rad", "Normalising scale of roll"),
    "ref_sd": ("m", "Normalising scale of suspension deflection"),
    "ref_re": ("m", "Normalising scale of relative eccentricity"),
    "ref_td": ("m", "Normalising scale of tyre deflection"),
    "ref_force": ("N", "Normalising scale of the actuator force"),
    "u_max": ("N", "Actuator force limit |f_act| <= u_max (hard)"),
    "sd_max": ("m", "Soft limit of |suspension deflection|"),
    "tdl_max": ("N", "Soft limit of |tyre dynamic load|"),
    "k_uef": ("N/m", "UEF stiffness of the prediction model (negative stiffness)"),
    "uef_residual": (None, "Hold the measured f_uef - k_uef*ecc over the horizon (else 0: model UEF only)"),
    "coord_iterations": (None, "Maximum coordination iterations per period"),
    "coord_tol": ("1", "Coordination stops when one iteration lowers the cost by less than this fraction"),
    "relaxation": ("1", "Jacobi relaxation factor; 0 = automatic"),
    "qp_max_iter": (None, "OSQP iteration limit per QP"),
    "qp_eps": ("1", "OSQP absolute and relative tolerance"),
    "centralised": (None, "Solve one centralised QP instead of the four corner QPs"),
    "terminal_lqr": (None, "LQR terminal cost (else none, as in the paper)"),
    "delay_compensation": (None, "Predict the state over the step until the forces apply"),
    "fast_filter": (
        "1",
        "Fraction of the fast (stator-rotor) modes' ringing removed from the measured state (0 = off)",
    ),
    "fast_cutoff": ("Hz", "Modes of the prediction model above this frequency count as fast"),
}

if set(_PARAMS) != set(DMPC_PARAMETERS):
    raise ImportError("DmpcController's parameter table disagrees with fmus.models.dmpc's names")


class DmpcController(ControllerSlave):
    model_name = "DmpcController"
    model_description = (
        "Distributed MPC of the active suspension (four corner QPs with OSQP, body predictor, "
        "relaxed Jacobi coordination), sampled at its own period"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = dmpc_parameter_defaults()
        for name, (unit, desc) in _PARAMS.items():
            kind = DMPC_PARAMETERS[name][1]
            self.declare(name, "parameter", unit, desc, start=defaults[name], kind=kind)
        self.declare_connectors()
        self.declare(
            "qp_failures",
            "output",
            None,
            "QPs that failed so far (safe action used)",
            kind="Integer",
            depends=[],
        )
        self.declare(
            "coord_iters",
            "output",
            None,
            "Coordination iterations of the last sample",
            kind="Integer",
            depends=[],
        )
        self.declare(
            "qp_iters",
            "output",
            None,
            "OSQP iterations of the last sample, all QPs",
            kind="Integer",
            depends=[],
        )
        self.declare(
            "coord_residual", "output", "1", "Last coordination change of the normalised plan", depends=[]
        )
        self.declare("cost", "output", "1", "Cost of the last plan (normalised eq. 32)", depends=[])

    def build_model(self):
        return controller_from_parameters({n: getattr(self, n) for n in _PARAMS})

    def after_sample(self):
        controller, last = self.model.law, self.model.law.last
        self.qp_failures = int(controller.qp_failures)
        if last is not None:
            self.coord_iters, self.qp_iters = int(last.iterations), int(last.qp_iterations)
            self.coord_residual, self.cost = float(last.residual), float(last.cost)
