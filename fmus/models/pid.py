"""PID baseline of the active suspension: modal PID on body heave, pitch and roll.

Per mode ``m`` (heave ``z_c`` m, pitch ``θ`` rad, roll ``φ`` rad, measured from the static
equilibrium; rates measured, so the D part differentiates nothing)::

    v_m = −(Kp_m e_m + Ki_m I_m + Kd_m ė_m)        (N for heave, N·m for pitch and roll)

The modal force/moments are distributed to the corners by the minimum-norm solution of
``G f = v`` with ``G = [1; l_θ; l_φ]`` (the body's heave force and moments of corner forces on the
body, docs/conventions.md), then saturated to ``|F_a| ≤ u_max``. Anti-windup by back-calculation
in modal coordinates: ``İ = e + (v − G f_sat)/(Ki·T_t)``, so a saturated corner bleeds the
integrator of the modes it carries.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .control import Measurement, SampledLaw
from .vertical import VerticalParams

__all__ = ["PidController", "PidParams", "MODES", "controller_from_parameters"]

MODES = ("heave", "pitch", "roll")


@dataclass(frozen=True)
class PidParams:
    """Gains per mode as ``(Kp, Ki, Kd)``: heave in N/m, N/(m·s), N·s/m; pitch and roll in N·m/rad,
    N·m/(rad·s), N·m·s/rad. ``period`` s; ``u_max`` N; ``tracking_time`` s (anti-windup)."""

    # calibrated on the coupled co-simulation to the paper's PID column (benchmarks/tune_dmpc.py)
    heave: tuple[float, float, float] = (429.0, 11.1, 4160.0)
    pitch: tuple[float, float, float] = (602.0, 18.2, 0.0)
    roll: tuple[float, float, float] = (5500.0, 5.54, 879.0)
    period: float = 5e-3
    u_max: float = 2000.0
    tracking_time: float = 0.05

    def __post_init__(self):
        for name in ("heave", "pitch", "roll"):
            g = getattr(self, name)
            if len(g) != 3 or not all(math.isfinite(v) and v >= 0 for v in g):
                raise ValueError(f"{name} gains must be three finite non-negative values, got {g}")
        for name in ("period", "u_max", "tracking_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v}")

    def gains(self) -> np.ndarray:
        """(3, 3): rows heave, pitch, roll; columns Kp, Ki, Kd."""
        return np.array([self.heave, self.pitch, self.roll], dtype=float)


class PidController:
    """The modal PID on a car of geometry ``vehicle`` (levers ``l_θ``, ``l_φ`` of Table A3)."""

    def __init__(self, params: PidParams | None = None, vehicle: VerticalParams | None = None):
        self.params = PidParams() if params is None else params
        vehicle = VerticalParams() if vehicle is None else vehicle
        self.G = np.vstack([np.ones(4), vehicle.lever_theta, vehicle.lever_phi])
        self.G_pinv = np.linalg.pinv(self.G)
        self.K = self.params.gains()
        self.reset()

    def reset(self):
        """Zero the integrators and the held output."""
        self.integral = np.zeros(3)
        self.u_held = np.zeros(4)

    def control(self, meas: Measurement, lookahead: float = 0.0) -> np.ndarray:
        """Corner forces ``F_a`` (4,) N for one sample; integrates over one period.

        ``lookahead`` is accepted for the common controller interface and not used. A non-finite
        measurement holds the previous output and leaves the integrators unchanged.
        """
        if not meas.is_finite():
            return self.u_held.copy()
        b = meas.body  # [ż_c, z_c, θ̇, θ, φ̇, φ]
        e = b[[1, 3, 5]]
        de = b[[0, 2, 4]]
        kp, ki, kd = self.K[:, 0], self.K[:, 1], self.K[:, 2]
        v = -(kp * e + ki * self.integral + kd * de)
        f_sat = np.clip(self.G_pinv @ v, -self.params.u_max, self.params.u_max)
        excess = v - self.G @ f_sat
        with np.errstate(divide="ignore", invalid="ignore"):
            bleed = np.where(ki > 0, excess / (ki * self.params.tracking_time), 0.0)
        # back-calculation anti-windup, forward Euler over one period
        self.integral = np.where(ki > 0, self.integral + self.params.period * (e + bleed), 0.0)
        self.u_held = f_sat
        return f_sat.copy()


def controller_from_parameters(values) -> SampledLaw:
    """The modal PID from flat parameters as the ``PidController`` FMU names them (``kp_<mode>``,
    ``ki_<mode>``, ``kd_<mode>`` for heave, pitch, roll; ``period``, ``u_max``,
    ``tracking_time``), with its sample period: what the FMU and the monolithic reference run."""
    gains = {m: tuple(float(values[f"{k}_{m}"]) for k in ("kp", "ki", "kd")) for m in MODES}
    params = PidParams(
        **gains,
        period=float(values["period"]),
        u_max=float(values["u_max"]),
        tracking_time=float(values["tracking_time"]),
    )
    return SampledLaw(PidController(params), params.period)
