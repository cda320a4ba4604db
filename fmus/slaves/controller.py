"""What every controller FMU of the ``controller`` slot shares (docs/design.md, section 3): its
inputs and outputs, and sampling a control law at its own period inside ``doStep``.

A subclass declares its parameters, then :meth:`ControllerSlave.declare_connectors`, and builds
its law in :meth:`~fmus.slaves.base.IwmSlave.build_model` as a
:class:`fmus.models.control.SampledLaw`-like object (``law``, ``period``). The forces computed at a
sample are those of the step's start and appear at its end: no output depends directly on an
input.
"""

from __future__ import annotations

from ..models.control import BODY_INPUTS, CORNER_INPUTS, Measurement, SampledController
from ..models.vertical import CORNERS
from .base import IwmSlave

__all__ = ["ControllerSlave"]


class ControllerSlave(IwmSlave):
    """Base of the controller-slot slaves (``DmpcController``, ``PidController``)."""

    default_step = 1e-3
    default_stop = 10.0

    def declare_connectors(self) -> None:
        """The slot's inputs (body, then per corner) and its outputs ``f_act_<c>``."""
        for name, (unit, desc) in BODY_INPUTS.items():
            self.declare(name, "input", unit, desc, start=0.0)
        for c in CORNERS:
            for key, (unit, desc) in CORNER_INPUTS.items():
                self.declare(f"{key}_{c}", "input", unit, f"{desc}, corner {c}", start=0.0)
        for c in CORNERS:
            self.declare(f"f_act_{c}", "output", "N", f"Active force, corner {c}, up on the body", depends=[])
        self.sampler: SampledController | None = None

    def setup_model(self):
        super().setup_model()
        self.sampler = SampledController(self.model.law, self.model.period)

    def after_sample(self) -> None:
        """Called after each sample (diagnostic outputs)."""

    def step(self, current_time, step_size):
        def meas():  # built only when a sample is due
            return Measurement.from_signals(lambda name: getattr(self, name))

        if self.sampler.advance(current_time, step_size, meas):
            for c, f in zip(CORNERS, self.sampler.output, strict=True):
                setattr(self, f"f_act_{c}", float(f))
            self.after_sample()
