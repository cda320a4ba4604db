"""Shared pieces of the active-suspension controllers (DMPC and PID).

- the controller connectors (:data:`BODY_INPUTS`, :data:`CORNER_INPUTS`, :func:`input_names`) and
  the :class:`Measurement` they map to, in the state order of the paper's decomposition (eq. 29):
  corner ``x_i = [ż_s, z_s, ż_r, z_r]``, body ``x_5 = [ż_c, z_c, θ̇, θ, φ̇, φ]``, corner
  disturbance ``w_i = [z_g, F_u]``, body disturbance ``w_5 = [a_x, a_y]``;
- exact zero-order-hold discretisation (:func:`zoh`);
- :class:`SampleHold`, the sample-and-hold clock with which a controller runs at its own period
  inside a co-simulation step;
- :class:`LinearPlant`, a continuous linear plant (the controllers' decomposed models).

The closed-loop linear-car harness of the tests and benchmarks (``simulate_car``, ``car_metrics``)
is in ``benchmarks/linear_car.py``, not here: everything in ``fmus/models`` is bundled into every FMU.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .vertical import CORNERS

__all__ = [
    "BODY_INPUTS",
    "CORNERS",
    "CORNER_INPUTS",
    "LinearPlant",
    "Measurement",
    "SampleHold",
    "SampledController",
    "SampledLaw",
    "input_names",
    "zoh",
]

# Connector name -> description and unit (docs/design.md §3, the controller slot).
BODY_INPUTS: dict[str, tuple[str, str]] = {
    "zc": ("m", "Body heave at the centre of gravity (from static equilibrium)"),
    "vzc": ("m/s", "Body heave velocity"),
    "pitch": ("rad", "Body pitch angle, positive nose down"),
    "pitch_rate": ("rad/s", "Body pitch rate"),
    "roll": ("rad", "Body roll angle, positive lifts the left side"),
    "roll_rate": ("rad/s", "Body roll rate"),
    "ax": ("m/s2", "Longitudinal acceleration of the body"),
    "ay": ("m/s2", "Lateral acceleration of the body"),
}
CORNER_INPUTS: dict[str, tuple[str, str]] = {
    "zs": ("m", "Stator (unsprung, suspension side) vertical displacement"),
    "vzs": ("m/s", "Stator vertical velocity"),
    "zr": ("m", "Rotor (wheel) vertical displacement"),
    "vzr": ("m/s", "Rotor vertical velocity"),
    "zg": ("m", "Road height under the tyre"),
    "f_uef": ("N", "Unbalanced electromagnetic force on the stator, positive up"),
}


def input_names() -> list[str]:
    """Every controller input name, in declaration order (body first, then per corner)."""
    names = list(BODY_INPUTS)
    for c in CORNERS:
        names += [f"{k}_{c}" for k in CORNER_INPUTS]
    return names


@dataclass(frozen=True)
class Measurement:
    """What the controller measures at one instant, arranged as the paper's subsystem vectors.

    ``corners``: (4, 4) rows ``x_i = [ż_s, z_s, ż_r, z_r]`` (m/s, m, m/s, m); ``body``: (6,)
    ``x_5 = [ż_c, z_c, θ̇, θ, φ̇, φ]`` (m/s, m, rad/s, rad, rad/s, rad); ``zg`` (4,) m;
    ``f_uef`` (4,) N; ``ax``, ``ay`` m/s².
    """

    corners: np.ndarray
    body: np.ndarray
    zg: np.ndarray
    f_uef: np.ndarray
    ax: float
    ay: float

    @classmethod
    def from_signals(cls, signals: Mapping[str, float] | Callable[[str], float]) -> Measurement:
        """Build from connector values (a mapping or a getter ``name -> value``)."""
        get = signals.__getitem__ if isinstance(signals, Mapping) else signals
        body = np.array(
            [get("vzc"), get("zc"), get("pitch_rate"), get("pitch"), get("roll_rate"), get("roll")],
            dtype=float,
        )
        corners = np.array(
            [[get(f"vzs_{c}"), get(f"zs_{c}"), get(f"vzr_{c}"), get(f"zr_{c}")] for c in CORNERS]
        )
        zg = np.array([get(f"zg_{c}") for c in CORNERS], dtype=float)
        f_uef = np.array([get(f"f_uef_{c}") for c in CORNERS], dtype=float)
        return cls(corners, body, zg, f_uef, float(get("ax")), float(get("ay")))

    @classmethod
    def from_vectors(cls, x: np.ndarray, w: np.ndarray) -> Measurement:
        """Build from the full state ``x = [x_1..x_4, x_5]`` (22,) and disturbance
        ``w = [z_g(4), f_uef(4), a_x, a_y]`` (10,) of the linear vertical model."""
        x = np.asarray(x, dtype=float)
        w = np.asarray(w, dtype=float)
        return cls(x[:16].reshape(4, 4).copy(), x[16:22].copy(), w[0:4].copy(), w[4:8].copy(), w[8], w[9])

    def state(self) -> np.ndarray:
        """The full state ``[x_1, x_2, x_3, x_4, x_5]`` (22,)."""
        return np.concatenate([self.corners.reshape(-1), self.body])

    def corner_disturbances(self) -> np.ndarray:
        """(4, 2) rows ``w_i = [z_g, F_u]``."""
        return np.column_stack([self.zg, self.f_uef])

    def body_disturbance(self) -> np.ndarray:
        """``w_5 = [a_x, a_y]`` (2,)."""
        return np.array([self.ax, self.ay])

    def is_finite(self) -> bool:
        return bool(
            np.all(np.isfinite(self.corners))
            and np.all(np.isfinite(self.body))
            and np.all(np.isfinite(self.zg))
            and np.all(np.isfinite(self.f_uef))
            and math.isfinite(self.ax)
            and math.isfinite(self.ay)
        )


def zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of ``ẋ = a x + b u`` over ``dt`` (s).

    ``expm([[a, b], [0, 0]]·dt) = [[Ad, Bd], [0, I]]``. Unlike the paper's ``I + τ·A`` (unstable
    for the stator-rotor mode at any millisecond period), this is exact for held inputs.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if b.ndim == 1:
        b = b[:, None]
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    n, m = a.shape[0], b.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * dt)
    return e[:n, :n], e[:n, n:]


class SampleHold:
    """Clock of a controller that samples at ``t0 + k·period`` and holds its output in between.

    A co-simulation step ``[t, t + h)`` that contains a sample instant samples once, with the
    inputs at ``t`` (the only ones the FMU has); several instants inside one long step collapse
    into one sample. Sample instants are counted with integers, so they do not drift.
    """

    def __init__(self, period: float, t0: float = 0.0):
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f"period must be positive and finite, got {period}")
        self.period = float(period)
        self.t0 = float(t0)
        self.next_index = 0

    def due(self, t: float, h: float) -> bool:
        """True if a sample instant falls in ``[t, t + h)``; advances the clock if so."""
        tol = 1e-9 * self.period  # communication points accumulate rounding error
        t_next = self.t0 + self.next_index * self.period
        if t_next >= t + h - tol:
            return False
        # first instant strictly after this step's last sample
        self.next_index = math.floor((t + h - tol - self.t0) / self.period) + 1
        return True

    def reset(self, t0: float = 0.0):
        self.t0 = float(t0)
        self.next_index = 0


@dataclass
class SampledLaw:
    """A control law and its sample period (s): what a controller FMU runs, and the form in
    which the monolithic reference takes a controller (:meth:`control` by connector names)."""

    law: object
    period: float

    def control(self, t: float, signals: Mapping[str, float], lookahead: float = 0.0) -> np.ndarray:
        """Forces f_act (4,) N from the controller inputs by name (a sample at ``t``, s)."""
        return self.law.control(Measurement.from_signals(signals), lookahead)


class SampledController:
    """A control law run at its own period inside co-simulation steps, output held in between.

    ``law.control(meas, lookahead) -> f_act`` (N). In :meth:`advance` over ``[t, t + h)``, a due
    sample computes the forces from the inputs at ``t``; they become the output at ``t + h`` (when
    the master reads them), hence ``lookahead = h`` and no direct feedthrough.
    """

    def __init__(self, law, period: float, n_out: int = 4):
        self.law = law
        self.clock = SampleHold(period)
        self.output = np.zeros(n_out)
        self.samples = 0

    def advance(self, t: float, h: float, meas: Measurement | Callable[[], Measurement]) -> bool:
        """Advance over ``[t, t + h)``; True if a sample was taken. ``meas`` may be a callable
        returning the measurement, then called only when a sample is due."""
        if not self.clock.due(t, h):
            return False
        if not isinstance(meas, Measurement):
            meas = meas()
        out = np.asarray(self.law.control(meas, h), dtype=float)
        # never hand a non-finite force to the vehicle (the laws do not produce one; belt and braces)
        self.output = np.where(np.isfinite(out), out, 0.0)
        self.samples += 1
        return True


@dataclass(frozen=True)
class LinearPlant:
    """Continuous linear plant ``ẋ = A x + B u + Bw w``, measured ``y = C x + D u + Ew w``."""

    A: np.ndarray
    B: np.ndarray
    Bw: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Ew: np.ndarray
