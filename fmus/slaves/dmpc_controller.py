"""DmpcController FMU: the distributed MPC of the active suspension (fmus/models/dmpc.py).

A thin mapping: parameters -> :class:`DmpcParams`, inputs -> :class:`Measurement`, the sampled
law -> outputs. The controller samples at its own ``period`` inside ``doStep`` from the inputs at
the step's start and holds its forces; they appear at the end of the step, so no output depends
directly on an input (``depends=[]``).
"""

from __future__ import annotations

from ..models.dmpc import DMPC_CONTROLLER_PARAMETERS, controller_from_parameters
from .controller import ControllerSlave

__all__ = ["DmpcController"]

#: The parameters this FMU declares (the model's table).
PARAMETERS = DMPC_CONTROLLER_PARAMETERS


class DmpcController(ControllerSlave):
    model_name = "DmpcController"
    model_description = (
        "Distributed MPC of the active suspension (four corner QPs with OSQP, body predictor, "
        "relaxed Jacobi coordination), sampled at its own period"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.declare_parameters(PARAMETERS)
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
        return controller_from_parameters(self.parameter_values(PARAMETERS))

    def after_sample(self):
        controller, last = self.model.law, self.model.law.last
        self.qp_failures = int(controller.qp_failures)
        if last is not None:
            self.coord_iters, self.qp_iters = int(last.iterations), int(last.qp_iterations)
            self.coord_residual, self.cost = float(last.residual), float(last.cost)
