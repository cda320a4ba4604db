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

from dataclasses import dataclass

import numpy as np

from .control import Measurement, SampledLaw
from .params import NON_NEGATIVE, POSITIVE, Param, Rule, as_tuple, check_fields, fields_from_parameters, table
from .vertical import VerticalParams

__all__ = ["PidController", "PidParams", "MODES", "PID_CONTROLLER_PARAMETERS", "controller_from_parameters"]

MODES = ("heave", "pitch", "roll")
_GAINS = Rule(NON_NEGATIVE, count=3)  # (Kp, Ki, Kd) of one mode
_PID_RULES = {
    "heave": _GAINS,
    "pitch": _GAINS,
    "roll": _GAINS,
    "period": Rule(POSITIVE),
    "u_max": Rule(POSITIVE),
    "tracking_time": Rule(POSITIVE),
}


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
        check_fields(self, _PID_RULES)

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


# -- the PidController FMU's parameters ----------------------------------------------------------
_D = PidParams()
_UNITS = {  # mode: units of kp, ki, kd
    "heave": ("N/m", "N/(m.s)", "N.s/m"),
    "pitch": ("N.m/rad", "N.m/(rad.s)", "N.m.s/rad"),
    "roll": ("N.m/rad", "N.m/(rad.s)", "N.m.s/rad"),
}
_GAIN_TEXT = ("Proportional gain", "Integral gain", "Derivative gain (on the measured rate)")

#: The one parameter table of the PidController FMU: ``kp_<mode>``, ``ki_<mode>``, ``kd_<mode>``
#: per mode, then the period, force limit and anti-windup time.
PID_CONTROLLER_PARAMETERS = table(
    *(
        Param(
            f"{k}_{m}",
            f"{m}[{j}]",
            "Real",
            _UNITS[m][j],
            f"{_GAIN_TEXT[j]}, {m}",
            getattr(_D, m)[j],
            NON_NEGATIVE,
        )
        for m in MODES
        for j, k in enumerate(("kp", "ki", "kd"))
    ),
    Param(
        "period", "period", "Real", "s", "Control period (sample-and-hold inside doStep)", _D.period, POSITIVE
    ),
    Param("u_max", "u_max", "Real", "N", "Actuator force limit |f_act| <= u_max", _D.u_max, POSITIVE),
    Param(
        "tracking_time",
        "tracking_time",
        "Real",
        "s",
        "Anti-windup back-calculation time",
        _D.tracking_time,
        POSITIVE,
    ),
)


def controller_from_parameters(values) -> SampledLaw:
    """The modal PID from flat parameters as the ``PidController`` FMU names them
    (:data:`PID_CONTROLLER_PARAMETERS`), with its sample period: what the FMU and the monolithic
    reference run."""
    kw = fields_from_parameters(PID_CONTROLLER_PARAMETERS, values)
    params = PidParams(**{k: as_tuple(v, 3) if k in MODES else v for k, v in kw.items()})
    return SampledLaw(PidController(params), params.period)
